"""Planner robustness figures (issue 7): the default optimizer on small inventories, and a burst
of concurrent /plan_structure clients.

    python benchmarks/bench_robustness_planner.py sweep [--seeds 1000] [--sizes 3 4 5]
    python benchmarks/bench_robustness_planner.py burst [--clients 50] [--runs 3]

``sweep``: for every n and seed, modules drawn by ``module_model.random_inventory(n,
default_rng(seed), 0.4)`` (masses U(1, 5.5) kg) are planned with the default method and that
seed. A run is a failure unless it returns an over-actuated layout of finite fitness, or refuses
with InfeasibleHoverError while the exhaustive baseline (hover constraint on) confirms that no
layout can hover. Prints failures, confirmed infeasible, how often the default optimizer matches
the exhaustive optimum, and the median plan time.

``burst``: starts the installed planner_node (needs ``source ros2_ws/env.sh``; uses
ROS_DOMAIN_ID from the environment, LOCALHOST discovery), then ``--clients`` client processes
that each discover the service, wait at a common start signal and send one request at the same
instant. Each request is answered (planned), refused as busy, or lost (no answer within
``--timeout`` s). Run once with the clients on PLAN_SERVICE_QOS (depth 256, what modquad-plan
--service uses) and once on rclpy's default service QoS (depth 10), ``--runs`` times each;
prints per-run counts and medians.
"""

from __future__ import annotations

import argparse
from collections import Counter
import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np


def sweep(sizes: list[int], seeds: int) -> None:
    from modquad_common.module_model import random_inventory
    from modquad_opt.errors import InfeasibleHoverError
    from modquad_opt.planner import plan, PlannerSettings

    print(f"default optimizer, {seeds} seeds per n (random_inventory(n, default_rng(seed), 0.4))")
    for n in sizes:
        failures: Counter[str] = Counter()
        infeasible = optimal = 0
        times = []
        for seed in range(seeds):
            modules = random_inventory(n, np.random.default_rng(seed), 0.4)
            start = time.perf_counter()
            try:
                result = plan(modules, PlannerSettings(method="default", seed=seed))
            except InfeasibleHoverError:
                times.append(time.perf_counter() - start)
                try:
                    plan(modules, PlannerSettings(method="exhaustive", seed=0))
                    failures["InfeasibleHoverError although exhaustive found a layout"] += 1
                except InfeasibleHoverError:
                    infeasible += 1
                continue
            except Exception as error:  # counted, not raised: the figure is how many fail
                failures[f"{type(error).__name__}: {str(error)[:60]}"] += 1
                continue
            times.append(time.perf_counter() - start)
            if not (result.structure.over_actuated and np.isfinite(result.fitness)):
                failures["not over-actuated"] += 1
                continue
            exact = plan(modules, PlannerSettings(method="exhaustive", seed=0))
            optimal += bool(np.isclose(result.fitness, exact.fitness, rtol=1e-9, atol=0.0))
        planned = seeds - sum(failures.values()) - infeasible
        print(
            f"n = {n}: failures {sum(failures.values())} / {seeds}, infeasible (confirmed by "
            f"exhaustive) {infeasible}, planned {planned}, equal to the exhaustive optimum "
            f"{optimal} / {planned}, "
            f"median plan time {1e3 * statistics.median(times):.1f} ms"
        )
        for reason, count in failures.most_common():
            print(f"    {count} x {reason}")


# ---------------------------------------------------------------- burst

_WORKER = "worker"
#: s a client process may take to discover the service (50 processes start on 2 shared cores).
DISCOVERY_TIMEOUT = 300.0


def worker(service: str, go_file: str, deep_queue: bool, timeout: float, index: int) -> None:
    """One client process: discover, say ready, wait for the go file, call once, report."""
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import qos_profile_services_default

    from modquad_common.inventory import load_inventory
    from modquad_common.ros.qos import PLAN_SERVICE_QOS
    from modquad_common.ros.structure_msgs import modules_to_msgs
    from modquad_msgs.srv import PlanStructure

    rclpy.init()
    node = Node(f"burst_client_{os.getpid()}")
    qos = PLAN_SERVICE_QOS if deep_queue else qos_profile_services_default
    client = node.create_client(PlanStructure, service, qos_profile=qos)
    request = PlanStructure.Request(
        modules=modules_to_msgs(load_inventory("case1")),
        method="default",
        seed=index,
        time_limit=0.0,
    )
    if not client.wait_for_service(timeout_sec=DISCOVERY_TIMEOUT):
        print(json.dumps({"outcome": "no service"}), flush=True)
        return
    print("ready", flush=True)
    give_up = time.monotonic() + DISCOVERY_TIMEOUT
    while not os.path.exists(go_file):
        if time.monotonic() > give_up:  # the parent is gone
            return
        time.sleep(0.001)
    future = client.call_async(request)
    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    if not future.done():
        outcome = "lost"
    elif future.result().success:
        outcome = "planned"
    elif "already running" in future.result().message:
        outcome = "busy"
    else:
        outcome = "refused: " + future.result().message[:60]
    print(json.dumps({"outcome": outcome}), flush=True)
    os._exit(0)  # the report is out; skip rclpy teardown (it can stall with 50 peers)


def burst_run(service: str, clients: int, deep_queue: bool, timeout: float) -> Counter[str]:
    with tempfile.TemporaryDirectory() as scratch:
        go_file = os.path.join(scratch, "go")
        processes = [
            subprocess.Popen(
                [
                    sys.executable,
                    __file__,
                    _WORKER,
                    service,
                    go_file,
                    str(int(deep_queue)),
                    str(timeout),
                    str(k),
                ],
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                text=True,
            )
            for k in range(clients)
        ]
        try:
            for process in processes:  # every client has discovered the service
                # Fast DDS may log (e.g. a shared-memory port in use) on stdout: skip such lines.
                line = process.stdout.readline().strip()
                while line and line != "ready" and not line.startswith("{"):
                    line = process.stdout.readline().strip()
                if line != "ready":
                    raise RuntimeError(f"a client did not start: {line[:200]!r}")
            Path(go_file).touch()
            outcomes: Counter[str] = Counter()
            for process in processes:
                try:
                    out, _ = process.communicate(timeout=timeout + 60)
                except subprocess.TimeoutExpired:  # hung after its answer (or without one)
                    process.kill()
                    out, _ = process.communicate()
                reports = [x for x in out.splitlines() if x.startswith("{")]
                outcomes[json.loads(reports[-1])["outcome"] if reports else "lost"] += 1
        finally:
            for process in processes:  # rclpy handles SIGTERM: kill what is left
                if process.poll() is None:
                    process.kill()
                    process.wait()
    return outcomes


def planner_executable() -> Path:
    """The installed planner_node (lib/modquad_opt/planner_node on AMENT_PREFIX_PATH)."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / "lib" / "modquad_opt" / "planner_node"
        if prefix and candidate.is_file():
            return candidate
    raise SystemExit(
        "planner_node is not installed: run bash ros2_ws/bootstrap.sh; source ros2_ws/env.sh"
    )


def burst(clients: int, runs: int, timeout: float) -> None:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    domain = os.environ.setdefault("ROS_DOMAIN_ID", "22")
    service = "/plan_burst_bench"
    log = tempfile.NamedTemporaryFile("w+", suffix=".log")
    node = subprocess.Popen(
        [
            str(planner_executable()),
            "--ros-args",
            "-r",
            "__node:=planner_burst_bench",
            "-r",
            f"/plan_structure:={service}",
            "-r",
            "/flight_structure:=/flight_burst_bench",
            "-r",
            "/structure_markers:=/markers_burst_bench",
        ],
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        deadline = time.monotonic() + 60.0
        while "ready" not in Path(log.name).read_text() and time.monotonic() < deadline:
            time.sleep(0.1)
        print(
            f"burst of {clients} client processes at one instant (ROS_DOMAIN_ID={domain}, case1 "
            f"requests, answer timeout {timeout:g} s; machine shared with other jobs)"
        )
        for deep_queue in (True, False):
            label = (
                "clients on PLAN_SERVICE_QOS (depth 256)"
                if deep_queue
                else "clients on rclpy default (depth 10)"
            )
            per_run = [burst_run(service, clients, deep_queue, timeout) for _ in range(runs)]
            for k, outcomes in enumerate(per_run):
                print(f"  {label}, run {k + 1}: {dict(sorted(outcomes.items()))}")
            keys = ("planned", "busy", "lost")
            medians = {key: statistics.median(o.get(key, 0) for o in per_run) for key in keys}
            answered = medians["planned"] + medians["busy"]
            print(
                f"  {label}: median answered {answered:g} (planned {medians['planned']:g}, busy "
                f"{medians['busy']:g}), refused otherwise / lost {medians['lost']:g} of {clients}"
            )
        if node.poll() is not None:
            print("  planner_node DIED during the burst")
        # rmw_fastrtps drops an answer to a client whose response reader the node has not yet
        # discovered (after waiting 100 ms); rclpy warns once per call site.
        dropped = Path(log.name).read_text().count("failed to send response")
        print(f"  planner_node log: 'failed to send response' warnings: {dropped} (shown once)")
    finally:
        node.terminate()
        node.wait(timeout=20)
        log.close()


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == _WORKER:
        service, go_file, deep, timeout, index = sys.argv[2:7]
        worker(service, go_file, deep == "1", float(timeout), int(index))
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sweep_parser = sub.add_parser("sweep")
    sweep_parser.add_argument("--seeds", type=int, default=1000)
    sweep_parser.add_argument("--sizes", type=int, nargs="+", default=[3, 4, 5])
    burst_parser = sub.add_parser("burst")
    burst_parser.add_argument("--clients", type=int, default=50)
    burst_parser.add_argument("--runs", type=int, default=3)
    burst_parser.add_argument("--timeout", type=float, default=30.0)
    args = parser.parse_args()
    if args.command == "sweep":
        sweep(args.sizes, args.seeds)
    else:
        burst(args.clients, args.runs, args.timeout)


if __name__ == "__main__":
    main()
