"""Simulator benchmarks: core real-time factor, and the node's achieved rates.

    PYTHONPATH=src/modquad_opt:src/modquad_sim python benchmarks/bench_sim.py          # core only
    source ros2_ws/env.sh && python benchmarks/bench_sim.py [--core-only]            # + node

1. Core: real-time factor (sim seconds per wall second) of :class:`Simulator` for n = 30 (the
   shipped case1 inventory, a 5 x 6 block) at 1 kHz physics with a new command every 10 ms (as
   the node does at 100 Hz), medians of 5 runs of 2 s sim time; also the pure ``step`` API one
   step per call, and n = 5 and n = 100 for the scaling. Target >= 20x for n = 30.
2. Node (needs rclpy and the installed workspace): achieved /odom rate vs the requested
   control_rate in realtime mode (a probe answers each /odom with a hover command), and the
   lockstep throughput as a real-time factor.

The machine is shared and noisy: each core figure is printed with the time of a fixed small numpy
operation measured in the same run, so runs on a loaded machine can be compared as ratios.
"""

from __future__ import annotations

import os
from pathlib import Path
import statistics
import sys
import tempfile
import time
import timeit

import numpy as np

REPO = Path(__file__).resolve().parent.parent
for extra in ("src/modquad_opt", "src/modquad_sim", "tests"):
    if str(REPO / extra) not in sys.path:
        sys.path.append(str(REPO / extra))

from modquad_common.body_state import make_state  # noqa: E402
from modquad_common.inventory import load_inventory, Module  # noqa: E402
from modquad_common.structure import FlightStructure  # noqa: E402
from modquad_sim.dynamics import StructureBody  # noqa: E402
from modquad_sim.simulation import (  # noqa: E402
    hover_command,
    SimConfig,
    SimParams,
    SimState,
    Simulator,
    step,
)

RUNS = 5


def block(modules, width):
    cells = np.array([[i % width, i // width] for i in range(len(modules))])
    return FlightStructure(tuple(modules), cells, 0.4)


def reference_op_us() -> float:
    """Time of one fixed small numpy op (180-element add), us: the machine-load yardstick."""
    x = np.random.default_rng(0).random(180)
    return min(timeit.repeat(lambda: x + 3.0, number=20000, repeat=3)) / 20000 * 1e6


def simulator_rtf(structure, sim_seconds=2.0) -> tuple[float, float]:
    """(wall-clock, CPU-time) real-time factors of 2 s of hover with 100 Hz commands. The CPU
    time of this process excludes the time other processes held the cores.
    """
    sim = Simulator(
        structure, SimConfig(initial_position=(0.0, 0.0, 50.0)), np.random.default_rng(0)
    )
    command = hover_command(structure)
    period = 10_000_000  # 100 Hz commands
    start, cpu = time.perf_counter(), time.process_time()
    for _ in range(round(sim_seconds * 100)):
        sim.set_command(command, sim.time_ns)
        sim.advance(period)
    return sim_seconds / (time.perf_counter() - start), sim_seconds / (time.process_time() - cpu)


def step_api_rtf(structure, steps=1000) -> float:
    params = SimParams(StructureBody.from_structure(structure))
    command = hover_command(structure)
    state = SimState(make_state((0.0, 0.0, 50.0)), command.copy())
    start = time.perf_counter()
    for _ in range(steps):
        state = step(state, command, params)
    return steps * params.dt / (time.perf_counter() - start)


def core() -> None:
    case1 = load_inventory("case1")
    structures = {
        5: block(load_inventory("five_equal"), 3),
        30: block(case1, 6),
        100: block(
            [Module(f"x{i}", m.mass, m.inertia, m.max_thrust) for i in range(4) for m in case1][
                :100
            ],
            10,
        ),
    }
    print(
        "core: Simulator.advance at 1 kHz physics, command every 10 ms "
        f"(median of {RUNS} runs of 2 s sim)"
    )
    for n, structure in structures.items():
        ref = reference_op_us()
        runs = [simulator_rtf(structure) for _ in range(RUNS)]
        rtfs = [wall for wall, _ in runs]
        rtf, cpu_rtf = statistics.median(rtfs), statistics.median(c for _, c in runs)
        print(
            f"  n = {n:3d}: real-time factor {rtf:6.1f}x wall ({1e3 / rtf:6.1f} us/step; runs "
            f"{min(rtfs):.1f}-{max(rtfs):.1f}x), {cpu_rtf:6.1f}x per CPU second; "
            f"reference numpy op {ref:.2f} us"
        )
    structure = structures[30]
    rtfs = [step_api_rtf(structure) for _ in range(RUNS)]
    print(
        "  n =  30, pure step() one step per call: "
        f"real-time factor {statistics.median(rtfs):6.1f}x"
    )


def node() -> None:
    # The probe and the simulator process must share one domain; DDS stays on this machine.
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    try:
        import rclpy  # noqa: F401
        from sim_helpers import command_msg, NodeProcess, share_file, spin_until, structure_msg
    except ImportError as error:
        print(f"node: skipped ({error}); source ros2_ws/env.sh first")
        return
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    import yaml

    from modquad_msgs.msg import FlightStructure as FlightStructureMsg
    from modquad_msgs.msg import ModuleCommandArray

    structure = block(load_inventory("case1"), 6)
    command = hover_command(structure)
    latched = QoSProfile(
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )

    def run(tmp: Path, name: str, overrides: dict, duration: float):
        override_file = tmp / f"{name}.yaml"
        override_file.write_text(
            yaml.safe_dump({"simulator_node": {"ros__parameters": overrides}})
        )
        args = [
            "--params-file",
            str(share_file("modquad_sim", "config/simulator.yaml")),
            "--params-file",
            str(override_file),
        ]
        sim = NodeProcess("modquad_sim", "simulator_node", args, tmp / f"{name}.log")
        context = rclpy.Context()
        rclpy.init(context=context)
        probe = rclpy.create_node(f"bench_{name}", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(probe)
        received: dict[int, float] = {}
        pub = probe.create_publisher(ModuleCommandArray, "module_commands", 10)

        def on_odom(msg):
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if stamp not in received:
                received[stamp] = time.monotonic()
                pub.publish(command_msg(command, "bench", msg.header.stamp))

        probe.create_subscription(Odometry, "odom", on_odom, 50)
        probe.create_publisher(FlightStructureMsg, "flight_structure", latched).publish(
            structure_msg(structure, "bench")
        )
        try:
            if not spin_until(executor, lambda: len(received) > 20, 30.0):
                raise RuntimeError(f"no /odom from the simulator: {sim.log()}")
            first = len(received)
            start = time.monotonic()
            spin_until(executor, lambda: False, duration)
            count = len(received) - first
            elapsed = time.monotonic() - start
            stamps = sorted(received)
            sim_span = (stamps[-1] - stamps[first]) * 1e-9
        finally:
            executor.shutdown()
            probe.destroy_node()
            rclpy.shutdown(context=context)
            sim.stop()
        return count / elapsed, sim_span / elapsed

    print("node: installed simulator_node, n = 30, probe answers every /odom over DDS (localhost)")
    with tempfile.TemporaryDirectory() as tmp:
        for rate in (50.0, 100.0, 200.0):
            rates = [
                run(
                    Path(tmp),
                    f"rt{int(rate)}_{k}",
                    {"control_rate": rate, "time_mode": "realtime"},
                    4.0,
                )[0]
                for k in range(3)
            ]
            print(
                f"  realtime, requested {rate:5.0f} Hz: "
                f"achieved /odom {statistics.median(rates):6.1f} Hz (median of 3 runs of 4 s)"
            )
        results = [
            run(Path(tmp), f"ls_{k}", {"control_rate": 100.0, "time_mode": "lockstep"}, 4.0)
            for k in range(3)
        ]
        print(
            "  lockstep, 100 Hz control: "
            f"{statistics.median(r[0] for r in results):6.1f} steps/s = "
            f"{statistics.median(r[1] for r in results):.2f}x real time (median of 3 runs of 4 s)"
        )


if __name__ == "__main__":
    core()
    if "--core-only" not in sys.argv:
        node()
