"""Re-planning (issue 11) on case1, and the default optimizer's scale figures.

Regimes, fixed before measuring:

* **Re-plan scenarios** (``--scenarios``): the current structure is the default optimizer's
  plan of case1 (seed 1). New inventories: case1 with 1, 2 and 5 modules removed (the first k
  of a fixed random order, seed 7) and case1 plus 3 new modules (masses U(1, 5.5) kg, seed 8).
  For each: the from-scratch fitness and its moves, the Pareto front (moves -> fitness), the
  wall time of the whole re-plan (median of ``--repeats`` runs, seed 0), the length of the
  docking sequence of the unlimited choice and of ``--max-moves`` (default 5), and their
  worst-step hover margins.
* **Scale** (``--scale``): inventories of n = 100 and 200 modules, masses U(1, 5.5) kg (seed 0,
  ``module_model.random_inventory``). The reference is the committed constant
  :data:`REFERENCE` (issue 17): the best of 5 seeds x 60 s of CPU of the default optimizer that
  never stops on stalls, printed by ``--reference``. The default optimizer with its default
  settings then runs for 1 s (n = 100) or 5 s (n = 200) of budget (seeds 1..5): its gap to the
  reference, every seed, median and worst (targets 0.1 % and 0.2 %); budgets count this
  process's CPU time (the search is single-threaded: on an idle machine that is its wall time;
  here it is what it got). Memory at n = 200 is the increase of the process's max RSS over one
  60 s run (``resource.getrusage``).
* **Re-plan time limit over the service** (``--service-limit``): the installed planner_node
  plans the 200 modules of ``--scale`` (2 s limit), then re-plans them from that structure with
  2 removed and 1 new module (SOURCE_GIVEN, unlimited moves, the whole front) under limits of
  2 and 5 s: the node's CPU time for each re-plan (``/proc/<pid>/stat``) against the limit
  (target <= 1.5x), the client's wall time, the front and the sequence length.
* **case2 spread** (``--case2``): the default optimizer with default settings on case2, seeds
  0..4: the spread (max - min) / |mean| of the final fitness.

The machine is shared (8 helpers on 2 cores): times are medians, compare ratios within a run.

Usage::

    source ros2_ws/env.sh
    python benchmarks/bench_reconfigure.py --scenarios [--repeats 3]
    python benchmarks/bench_reconfigure.py --scale
    nice -n 10 python benchmarks/bench_reconfigure.py --reference   # ~10 min CPU: REFERENCE
    # (or one process per n, --sizes 100 and --sizes 200: ~5 min CPU each)
    python benchmarks/bench_reconfigure.py --service-limit
    python benchmarks/bench_reconfigure.py --case2
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import resource
import statistics
import subprocess
import tempfile
import time

import numpy as np
from threadpoolctl import threadpool_limits

from modquad_common.inventory import load_inventory
from modquad_common.module_model import random_inventory
from modquad_opt.model.fitness import FitnessModel
from modquad_opt.planner import plan, PlannerSettings
from modquad_opt.reconfigure.replan import reconfigure, ReconfigureSettings
from modquad_opt.search.iterated_local_search import LocalSearchSettings, run_iterated_local_search
from modquad_opt.search.optimizer import Budget

L = 0.4
#: Issue 17: the best fitness of 5 seeds x 60 s CPU of the default optimizer without stall stop
#: on random_inventory(n, default_rng(0), 0.4), printed by
#: ``nice -n 10 python benchmarks/bench_reconfigure.py --reference --sizes 100`` (and
#: ``--sizes 200``). n = 100: 2026-12-24, seeds 100..104 all -1798.740072 (spread 0.000 %).
#: n = 200: 2026-12-24, seeds 100..104: -6954.966418, -6954.962254, -6953.736985, -6953.711255,
#: -6953.736985 (spread 0.018 %).
REFERENCE = {100: -1798.740072, 200: -6953.711255}
#: Budget (s CPU) and target gap (%) per n of --scale.
SCALE = {100: (1.0, 0.1), 200: (5.0, 0.2)}


def scenarios(repeats: int, max_moves: int) -> None:
    case1 = load_inventory("case1")
    current = plan(case1, PlannerSettings(seed=1)).structure
    order = np.random.default_rng(7).permutation(len(case1))
    extra = random_inventory(3, np.random.default_rng(8), L, prefix="new")
    cases = {
        f"{k} removed": tuple(m for i, m in enumerate(case1) if i not in set(order[:k]))
        for k in (1, 2, 5)
    }
    cases["3 added"] = tuple(case1) + extra
    print(
        f"current: case1 planned by the default optimizer (seed 1), fitness "
        f"{plan(case1, PlannerSettings(seed=1)).fitness:.4f}"
    )
    for name, modules in cases.items():
        times, cpu = [], []
        with threadpool_limits(limits=1, user_api="blas"):
            for _ in range(repeats):
                start, start_cpu = time.perf_counter(), time.process_time()
                result = reconfigure(
                    current, modules, ReconfigureSettings(), np.random.default_rng(0)
                )
                times.append(time.perf_counter() - start)
                cpu.append(time.process_time() - start_cpu)
            limited = reconfigure(
                current,
                modules,
                ReconfigureSettings(max_moves=max_moves, pareto=False),
                np.random.default_rng(0),
            )
        front = ", ".join(f"{p.moves}:{p.fitness:.3f}" for p in result.front)
        print(f"\n== case1, {name} ({len(modules)} modules)")
        print(f"from scratch: fitness {result.scratch.fitness:.4f}, {result.scratch.moves} moves")
        print(f"Pareto front (moves:fitness): {front}")
        print(
            f"time for the whole front + sequence: median {statistics.median(times):.2f} s wall, "
            f"{statistics.median(cpu):.2f} s CPU ({repeats} runs)"
        )
        for label, res in (("unlimited", result), (f"max {max_moves} moves", limited)):
            seq = res.sequence
            print(
                f"{label}: chosen {res.chosen.moves} moves, fitness {res.chosen.fitness:.4f}; "
                f"sequence "
                f"{len(seq.steps)} steps (lower bound {seq.lower_bound}, minimal {seq.minimal}, "
                f"exact order {seq.exact}), worst-step margin {seq.worst_margin:.2f} N, "
                f"infeasible steps {list(seq.infeasible_steps) or 'none'}"
            )


def _cpu_run(model, settings, seed, time_limit):
    """One run with its budget on this process's CPU time (the machine is shared: wall time is
    not what the optimizer gets); returns the result and the CPU time used, s.
    """
    with threadpool_limits(limits=1, user_api="blas"):
        start = time.process_time()
        budget = Budget(time_limit, clock=time.process_time)
        result = run_iterated_local_search(model, settings, np.random.default_rng(seed), budget)
        return result, time.process_time() - start


def reference(reference_time: float, seeds: int, sizes: list[int]) -> None:
    """The best of ``seeds`` runs of ``reference_time`` s CPU each, per n (REFERENCE)."""
    never_stop = LocalSearchSettings(max_stall_descents=10**9)
    for n in sizes:
        model = FitnessModel.from_modules(random_inventory(n, np.random.default_rng(0), L), L)
        rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        finals = []
        for seed in range(seeds):
            result, used = _cpu_run(model, never_stop, 100 + seed, reference_time)
            finals.append(result.fitness)
            print(
                f"n = {n}, seed {100 + seed}: {result.fitness:.6f} ({used:.1f} s CPU)", flush=True
            )
        rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        print(
            f"REFERENCE[{n}] = {max(finals):.6f}  # best of {seeds} x {reference_time:g} s CPU; "
            f"spread {100 * (max(finals) - min(finals)) / abs(max(finals)):.3f} %; max RSS grew "
            f"by {(rss1 - rss0) / 1024:.1f} MB (process {rss1 / 1024:.1f} MB)",
            flush=True,
        )


def scale(seeds: int, sizes: list[int]) -> None:
    for n in sizes:
        budget, target = SCALE[n]
        ref = REFERENCE[n]
        if ref is None:
            raise SystemExit(f"REFERENCE[{n}] is not set: run --reference first")
        model = FitnessModel.from_modules(random_inventory(n, np.random.default_rng(0), L), L)
        gaps, used = [], []
        for seed in range(1, seeds + 1):
            short, cpu = _cpu_run(model, LocalSearchSettings(), seed, budget)
            gaps.append(100.0 * (ref - short.fitness) / abs(ref))
            used.append(cpu)
        print(
            f"n = {n}: reference {ref:.4f}; within {budget:.0f} s CPU: gaps "
            f"{', '.join(f'{g:.3f}' for g in gaps)} % (seeds 1..{seeds}); median "
            f"{statistics.median(gaps):.3f} %, worst {max(gaps):.3f} % (target {target} % in "
            f"every seed: {'met' if max(gaps) <= target else 'NOT met'}); CPU used median "
            f"{statistics.median(used):.2f} s",
            flush=True,
        )


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far, s (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def service_limit(limits: list[float]) -> None:
    from bench_robustness_planner import planner_executable
    import rclpy
    from rclpy.node import Node

    from modquad_common.ros.qos import PLAN_SERVICE_QOS
    from modquad_common.ros.structure_msgs import modules_to_msgs
    from modquad_msgs.srv import PlanStructure

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    domain = os.environ.setdefault("ROS_DOMAIN_ID", "23")
    log = tempfile.NamedTemporaryFile("w+", suffix=".log")
    service = "/plan_limit_bench"
    node = subprocess.Popen(
        [
            str(planner_executable()),
            "--ros-args",
            "-r",
            "__node:=planner_limit_bench",
            "-r",
            f"/plan_structure:={service}",
            "-r",
            "/flight_structure:=/flight_limit_bench",
            "-r",
            "/structure_markers:=/markers_limit_bench",
        ],
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    rclpy.init()
    client_node = Node("bench_reconfigure_limit")
    client = client_node.create_client(PlanStructure, service, qos_profile=PLAN_SERVICE_QOS)
    try:
        if not client.wait_for_service(timeout_sec=60.0):
            raise SystemExit(f"{service} did not appear:\n{Path(log.name).read_text()}")

        def call(request):
            future = client.call_async(request)
            rclpy.spin_until_future_complete(client_node, future, timeout_sec=600.0)
            return future.result()

        modules = random_inventory(200, np.random.default_rng(0), L)
        first = call(
            PlanStructure.Request(modules=modules_to_msgs(modules), seed=1, time_limit=2.0)
        )
        assert first.success, first.message
        fewer = [m for k, m in enumerate(modules) if k not in (7, 99)]
        fewer += list(random_inventory(1, np.random.default_rng(9), L, prefix="new"))
        print(
            f"re-plan of 200 modules over the service (2 removed, 1 new, unlimited moves, whole "
            f"front), ROS_DOMAIN_ID={domain}; 1-min load {os.getloadavg()[0]:.2f}"
        )
        for limit in limits:
            request = PlanStructure.Request(
                modules=modules_to_msgs(fewer), seed=1, time_limit=limit, max_moves=-1
            )
            request.source = PlanStructure.Request.SOURCE_GIVEN
            request.current_structure = first.structure
            request.pareto = True
            cpu0, wall0 = _cpu_seconds(node.pid), time.perf_counter()
            reply = call(request)
            cpu, wall = _cpu_seconds(node.pid) - cpu0, time.perf_counter() - wall0
            assert reply.success, reply.message
            print(
                f"  limit {limit:g} s: node CPU {cpu:.2f} s = {cpu / limit:.2f}x the limit "
                f"(target <= 1.5x), client wall {wall:.2f} s, stopped by {reply.stopped_by}, "
                f"front {len(reply.pareto_front)} points (moves {reply.pareto_front[0].moves}.."
                f"{reply.pareto_front[-1].moves}), {len(reply.docking_sequence)} steps; "
                f"1-min load {os.getloadavg()[0]:.2f}",
                flush=True,
            )
    finally:
        client_node.destroy_node()
        rclpy.shutdown()
        node.terminate()
        node.wait(timeout=20)
        log.close()


def case2_spread(seeds: int) -> None:
    model = FitnessModel.from_modules(load_inventory("case2"), L)
    finals, cpu = [], []
    for seed in range(seeds):
        result, used = _cpu_run(model, LocalSearchSettings(), seed, 0.0)
        finals.append(result.fitness)
        cpu.append(used)
    spread = (max(finals) - min(finals)) / abs(statistics.mean(finals))
    print(
        f"case2, default settings, seeds 0..{seeds - 1}: final fitness "
        f"{', '.join(f'{f:.4f}' for f in finals)}; spread {100 * spread:.4f} % (target 0.01 %); "
        f"CPU time median {statistics.median(cpu):.2f} s"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", action="store_true")
    parser.add_argument("--scale", action="store_true")
    parser.add_argument("--case2", action="store_true")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--max-moves", type=int, default=5)
    parser.add_argument("--reference", action="store_true", help="compute REFERENCE")
    parser.add_argument("--reference-time", type=float, default=60.0)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--service-limit", action="store_true")
    parser.add_argument("--limits", default="2,5", help="s, for --service-limit")
    parser.add_argument(
        "--sizes", default="100,200", help="n of --reference and --scale (one process each)"
    )
    args = parser.parse_args()
    if not (args.scenarios or args.scale or args.case2 or args.reference or args.service_limit):
        args.scenarios = args.scale = args.case2 = True
    sizes = [int(v) for v in args.sizes.split(",")]
    if any(n not in SCALE for n in sizes):
        parser.error(f"--sizes: each of {sorted(SCALE)}")
    if args.reference:
        reference(args.reference_time, args.seeds, sizes)
    if args.scenarios:
        scenarios(args.repeats, args.max_moves)
    if args.scale:
        scale(args.seeds, sizes)
    if args.service_limit:
        service_limit([float(v) for v in args.limits.split(",")])
    if args.case2:
        case2_spread(5)


if __name__ == "__main__":
    main()
