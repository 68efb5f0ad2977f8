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
  ``module_model.random_inventory``). The reference is the best fitness of one 30 s run of the
  default optimizer that never stops on stalls (seed 0). The default optimizer with its default
  settings then runs for 1 s (n = 100) or 5 s (n = 200) of budget (seeds 1..3): its gap to the
  reference, median and worst; budgets count this process's CPU time (the search is
  single-threaded: on an idle machine that is its wall time; here it is what it got). Memory at
  n = 200 is the increase of the process's max RSS over the run (``resource.getrusage``).
* **case2 spread** (``--case2``): the default optimizer with default settings on case2, seeds
  0..4: the spread (max - min) / |mean| of the final fitness.

The machine is shared (8 helpers on 2 cores): times are medians, compare ratios within a run.

Usage::

    source ros2_ws/env.sh
    python benchmarks/bench_reconfigure.py --scenarios [--repeats 3]
    python benchmarks/bench_reconfigure.py --scale [--reference-time 30]
    python benchmarks/bench_reconfigure.py --case2
"""

from __future__ import annotations

import argparse
import resource
import statistics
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


def scale(reference_time: float, seeds: int) -> None:
    for n, budget, target in ((100, 1.0, 0.1), (200, 5.0, 0.5)):
        modules = random_inventory(n, np.random.default_rng(0), L)
        model = FitnessModel.from_modules(modules, L)
        rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        never_stop = LocalSearchSettings(max_stall_descents=10**9)
        ref, _ = _cpu_run(model, never_stop, 0, reference_time)
        rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        gaps = []
        for seed in range(1, seeds + 1):
            short, _ = _cpu_run(model, LocalSearchSettings(), seed, budget)
            gaps.append(100.0 * (ref.fitness - short.fitness) / abs(ref.fitness))
        print(
            f"n = {n}: reference ({reference_time:.0f} s CPU run) {ref.fitness:.4f}; "
            f"within {budget:.0f} s CPU budget: gap median {statistics.median(gaps):.3f} %, "
            f"worst {max(gaps):.3f} % (target {target} %), seeds 1..{seeds}",
            flush=True,
        )
        if n == 200:
            print(
                f"n = 200: max RSS grew by {(rss1 - rss0) / 1024:.1f} MB during the reference run "
                f"(process max RSS {rss1 / 1024:.1f} MB)",
                flush=True,
            )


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
    parser.add_argument("--reference-time", type=float, default=30.0)
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    if not (args.scenarios or args.scale or args.case2):
        args.scenarios = args.scale = args.case2 = True
    if args.scenarios:
        scenarios(args.repeats, args.max_moves)
    if args.scale:
        scale(args.reference_time, args.seeds)
    if args.case2:
        case2_spread(5)


if __name__ == "__main__":
    main()
