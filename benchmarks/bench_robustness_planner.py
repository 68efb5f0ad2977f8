"""Planner robustness figures (issue 7): the default optimizer on small inventories, and a burst
of concurrent /plan_structure clients.

    python benchmarks/bench_robustness_planner.py sweep [--seeds 1000] [--sizes 3 4 5]
    python benchmarks/bench_robustness_planner.py burst [--clients 50] [--runs 3]
        [--queues both|deep|default] [--protocols plain primed]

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
``--timeout`` s). Run with the clients on PLAN_SERVICE_QOS (depth 256, what modquad-plan
--service uses) and on rclpy's default service QoS (depth 10) (``--queues``), each client calling
once right after ``wait_for_service`` (``plain``) or first waiting for the answer to a probe
(``primed``: :func:`modquad_common.ros.service_client.wait_for_response_path`), ``--runs`` times
each; prints per-run counts, the answers the node's rmw dropped (counted in its log: rclpy's
"failed to send response" warning, shown for every drop), and the totals.
"""

from __future__ import annotations

import argparse
from collections import Counter
import json
import os
from pathlib import Path
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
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
#: s a reliable (primed) client waits for an answer before it re-sends its request.
ANSWER_RETRY = 10.0


def worker(
    service: str, go_file: str, deep_queue: bool, timeout: float, index: int, primed: bool
) -> None:
    """One client process: discover, (``primed``: get one answer to a probe first), say ready,
    wait for the go file, call once, report.
    """
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import qos_profile_services_default

    from modquad_common.inventory import load_inventory
    from modquad_common.ros.qos import PLAN_SERVICE_QOS
    from modquad_common.ros.structure_msgs import modules_to_msgs
    from modquad_msgs.srv import PlanStructure

    started = time.monotonic()

    def phase(name: str) -> None:  # on stderr (a file per client with --log-dir)
        print(f"{time.monotonic() - started:8.2f} s {name}", file=sys.stderr, flush=True)

    rclpy.init()
    node = Node(f"burst_client_{os.getpid()}")
    phase("node created")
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
        leave(node)
    phase("service found")
    probes = 0
    if primed:
        from rclpy.executors import SingleThreadedExecutor

        from modquad_common.ros.service_client import wait_for_response_path

        executor = SingleThreadedExecutor()
        executor.add_node(node)
        probes = wait_for_response_path(
            client, PlanStructure.Request(), executor, time.monotonic() + DISCOVERY_TIMEOUT
        )
        if not probes:
            print(json.dumps({"outcome": "no probe answer"}), flush=True)
            leave(node)
        phase(f"probe answered after {probes} probe(s)")
    print("ready", flush=True)
    give_up = time.monotonic() + DISCOVERY_TIMEOUT
    while not os.path.exists(go_file):
        if time.monotonic() > give_up:  # the parent is gone
            leave(node)
        time.sleep(0.001)
    phase("go")
    attempts = 1
    if primed:  # re-sent (after a probe) while no answer comes within ANSWER_RETRY s
        from modquad_common.ros.service_client import call_reliably

        answer, attempts = call_reliably(
            client,
            request,
            PlanStructure.Request(),
            executor,
            time.monotonic() + timeout,
            ANSWER_RETRY,
        )
    else:
        future = client.call_async(request)
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        answer = future.result() if future.done() else None
    if answer is None and attempts == 0:
        outcome = "no path"  # no probe answered again after the go: the request was not sent
    elif answer is None:
        outcome = "lost"
    elif answer.success:
        outcome = "planned"
    elif "already running" in answer.message:
        outcome = "busy"
    else:
        outcome = "refused: " + answer.message[:60]
    phase(f"{outcome} ({attempts} attempt(s))")
    print(json.dumps({"outcome": outcome, "probes": probes, "attempts": attempts}), flush=True)
    leave(node)


def leave(node) -> None:
    """Exit after destroying the node and shutting rclpy down: a process that ends without it
    (os._exit, SIGKILL) can leave a Fast DDS shared-memory port locked, and later participants
    that get its port block in SharedMemManager::Port::regenerate_port (seen in gdb). If the
    teardown itself hangs, the parent kills the process after its answer timeout.
    """
    import rclpy

    node.destroy_node()
    rclpy.try_shutdown()
    sys.stdout.flush()
    os._exit(0)


def burst_run(
    service: str,
    clients: int,
    deep_queue: bool,
    timeout: float,
    primed: bool,
    log_dir: Path | None = None,
    env: dict[str, str] | None = None,
) -> tuple[Counter[str], int]:
    """(outcomes, probes sent beyond one per client) of one burst (each client's phases with
    their times in ``log_dir``/client_K.log when given).
    """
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
                    str(int(primed)),
                ],
                stdout=subprocess.PIPE,
                stderr=open(log_dir / f"client_{k}.log", "w")  # noqa: SIM115 (child owns it)
                if log_dir
                else subprocess.DEVNULL,
                text=True,
                env=env,
            )
            for k in range(clients)
        ]
        lines: list[list[str]] = [[] for _ in processes]
        ready = [threading.Event() for _ in processes]
        reported = [threading.Event() for _ in processes]

        def read(k: int) -> None:  # every line of client k; "ready" and its report set events
            for raw in processes[k].stdout:
                line = raw.strip()
                lines[k].append(line)
                if line == "ready":
                    ready[k].set()
                elif line.startswith("{"):
                    reported[k].set()

        readers = [threading.Thread(target=read, args=(k,), daemon=True) for k in range(clients)]
        for reader in readers:
            reader.start()
        try:
            # Fast DDS may log on stdout (e.g. a shared-memory port in use): only "ready" counts.
            deadline = time.monotonic() + DISCOVERY_TIMEOUT
            for event in ready:
                event.wait(max(0.0, deadline - time.monotonic()))
            outcomes: Counter[str] = Counter()
            for k, process in enumerate(processes):
                if not ready[k].is_set():  # never discovered the service: sent nothing
                    process.send_signal(signal.SIGINT)  # rclpy shuts down; killed if it hangs
                    outcomes["did not start"] += 1
            Path(go_file).touch()
            extra_probes = resent = 0
            deadline = time.monotonic() + timeout + 60  # the clients give up after timeout
            for k in range(clients):
                if not ready[k].is_set():
                    continue
                reported[k].wait(max(0.0, deadline - time.monotonic()))
                reports = [json.loads(x) for x in lines[k] if x.startswith("{")]
                outcomes[reports[-1]["outcome"] if reports else "lost"] += 1
                extra_probes += max(0, reports[-1].get("probes", 0) - 1) if reports else 0
                resent += max(0, reports[-1].get("attempts", 1) - 1) if reports else 0
        finally:
            for process in processes:  # SIGINT first (a clean rclpy shutdown), then SIGKILL
                if process.poll() is None:
                    process.send_signal(signal.SIGINT)
            give_up = time.monotonic() + 20.0
            for process in processes:
                try:
                    process.wait(timeout=max(0.1, give_up - time.monotonic()))
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()
    outcomes["resent requests"] = resent
    return outcomes, extra_probes


def planner_executable() -> Path:
    """The installed planner_node (lib/modquad_opt/planner_node on AMENT_PREFIX_PATH)."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / "lib" / "modquad_opt" / "planner_node"
        if prefix and candidate.is_file():
            return candidate
    raise SystemExit(
        "planner_node is not installed: run bash ros2_ws/bootstrap.sh; source ros2_ws/env.sh"
    )


#: What the planner node's log says when rmw_fastrtps drops an answer (rclpy's RuntimeWarning
#: "failed to send response (timeout): client will not receive response"; printed for every
#: drop with PYTHONWARNINGS=always::RuntimeWarning).
DROPPED_ANSWER = "failed to send response"


def burst(
    clients: int,
    runs: int,
    timeout: float,
    queues: str,
    protocols: list[str],
    log_dir: Path | None = None,
    transport: str = "default",
) -> None:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    domain = os.environ.setdefault("ROS_DOMAIN_ID", "22")
    service = "/plan_burst_bench"
    log = tempfile.NamedTemporaryFile("w+", suffix=".log")
    # udp: Fast DDS without its shared-memory transport (no interprocess port locks)
    client_env = dict(os.environ)
    if transport == "udp":
        client_env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    node_env = dict(client_env, PYTHONWARNINGS="always::RuntimeWarning", PYTHONUNBUFFERED="1")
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
        env=node_env,
    )
    try:
        deadline = time.monotonic() + 60.0
        while "ready" not in Path(log.name).read_text() and time.monotonic() < deadline:
            time.sleep(0.1)
        start = time.monotonic()
        print(
            f"burst of {clients} client processes at one instant (ROS_DOMAIN_ID={domain}, case1 "
            f"requests, answer timeout {timeout:g} s, Fast DDS transports: "
            f"{'UDPv4 only' if transport == 'udp' else 'default (shared memory + UDPv4)'}; "
            f"machine shared with other jobs; 1-min load {os.getloadavg()[0]:.1f})"
        )
        depths = {"both": (True, False), "deep": (True,), "default": (False,)}[queues]
        for primed in (p == "primed" for p in protocols):
            for deep_queue in depths:
                label = (
                    "PLAN_SERVICE_QOS (depth 256)" if deep_queue else "rclpy default (depth 10)"
                ) + (
                    ", reliable (probe answered first, re-sent without answer)"
                    if primed
                    else ", plain call"
                )
                per_run = []
                for k in range(runs):
                    before = Path(log.name).read_text().count(DROPPED_ANSWER)
                    run_logs = None
                    if log_dir is not None:
                        run_logs = log_dir / f"{'primed' if primed else 'plain'}_run{k + 1}"
                        run_logs.mkdir(parents=True, exist_ok=True)
                    outcomes, extra = burst_run(
                        service, clients, deep_queue, timeout, primed, run_logs, client_env
                    )
                    dropped = Path(log.name).read_text().count(DROPPED_ANSWER) - before
                    per_run.append(outcomes)
                    print(
                        f"  {label}, run {k + 1}: {dict(sorted(outcomes.items()))}; answers the "
                        f"node's rmw dropped: {dropped}; probes resent: {extra}",
                        flush=True,
                    )
                keys = ("planned", "busy", "lost")
                totals = {key: sum(o.get(key, 0) for o in per_run) for key in keys}
                print(
                    f"  {label}: {runs} runs x {clients} clients: lost {totals['lost']} in all "
                    f"(runs with a loss: {sum(1 for o in per_run if o.get('lost', 0))}), "
                    f"planned {totals['planned']}, busy {totals['busy']}",
                    flush=True,
                )
        if node.poll() is not None:
            print("  planner_node DIED during the burst")
        usage = os.times()
        print(
            f"  wall {time.monotonic() - start:.0f} s, CPU of the clients "
            f"{usage.children_user + usage.children_system:.0f} s, 1-min load "
            f"{os.getloadavg()[0]:.1f}"
        )
    finally:
        node.terminate()
        node.wait(timeout=20)
        log.close()


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == _WORKER:
        service, go_file, deep, timeout, index, primed = sys.argv[2:8]
        worker(service, go_file, deep == "1", float(timeout), int(index), primed == "1")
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
    burst_parser.add_argument(
        "--queues", choices=("both", "deep", "default"), default="both", help="client QoS depth"
    )
    burst_parser.add_argument(
        "--protocols",
        nargs="+",
        choices=("plain", "primed"),
        default=["plain", "primed"],
        help="plain: call once after wait_for_service; primed: first get an answer to a probe",
    )
    burst_parser.add_argument("--log-dir", type=Path, help="each client's phases, per run")
    burst_parser.add_argument(
        "--transport",
        choices=("default", "udp"),
        default="default",
        help="Fast DDS transports of the node and the clients (udp: FASTDDS_BUILTIN_TRANSPORTS="
        "UDPv4, no shared memory)",
    )
    args = parser.parse_args()
    if args.command == "sweep":
        sweep(args.sizes, args.seeds)
    else:
        burst(
            args.clients,
            args.runs,
            args.timeout,
            args.queues,
            args.protocols,
            args.log_dir,
            args.transport,
        )


if __name__ == "__main__":
    main()
