"""Simulator benchmarks: core real-time factor, the node's achieved rates, the ROS loop.

    PYTHONPATH=src/modquad_opt:src/modquad_sim python benchmarks/bench_sim.py          # core only
    source ros2_ws/env.sh && python benchmarks/bench_sim.py [--core-only]            # + nodes
    source ros2_ws/env.sh && python benchmarks/bench_sim.py --loop-only \
        --configs /path/to/old/ros2_ws,:single_threaded,:events   # before/after in one run

1. Core: real-time factor (sim seconds per wall second) of :class:`Simulator` for n = 30 (the
   shipped case1 inventory, a 5 x 6 block) at 1 kHz physics with a new command every 10 ms (as
   the node does at 100 Hz), medians of 5 runs of 2 s sim time; also the pure ``step`` API one
   step per call, and n = 5 and n = 100 for the scaling. Target >= 20x for n = 30.
2. Node (needs rclpy and the installed workspace): achieved /odom rate vs the requested
   control_rate in realtime mode (a probe answers each /odom with a hover command), and the
   lockstep throughput as a real-time factor.
3. Loop (``--loop-only`` runs only this): the installed simulator_node + controller_node in
   lockstep (case1, n = 30, a 5 x 6 block, hovering at its start point 1 m up: limits not
   binding), and the 4-node flight of run_flight.sh (planner_node plans case1 over
   /plan_structure, simulator from the ground, controller hovering at 1 m, recorder keeping
   every topic). A probe follows /clock; each window is LOOP_SECONDS of wall time after
   LOOP_WARMUP of sim time. Printed per configuration: real-time factor, each node's CPU (cores
   used in the window), CPU seconds per sim second, the 1-min load range, and for the flight
   whether the bag kept every control period of each per-period topic. ``--configs`` compares
   workspaces (another checkout's bootstrapped ros2_ws: before/after) and MODQUAD_EXECUTOR
   values in one run, interleaved round by round (``--rounds N``, default 3: more rounds for a
   loaded machine; ``--setup pair|flight`` runs one of the two). ``MODQUAD_BENCH_PROFILE=DIR``
   runs every node under cProfile (DIR/<node>.prof).
4. Period (``--period`` runs only this): the simulator core's CPU per 100 Hz control period at
   n = 30 -- what simulator_node and modquad-fly call once per period: set_command, advance by
   10 ms (RK4 at 1 kHz with the actuator lags), state, module availability, measure -- calm and
   in wind, gusts and a payload step; medians of ``--period-runs`` runs of 200 periods, CPU
   time of a child process with one BLAS thread. ``--baseline DIR`` (another checkout) runs
   its core the same way, in turns with this one's, and prints the ratio.
5. Profile (``--profile`` runs only this): the per-stage cost of one control period in each node
   of the pair, measured in-process (cores, message builders and parsers, serialisation,
   publish); the executor, rcl and DDS are what the loop costs beyond their sum.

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


# ------------------------------------------------------------------ core cost per period
PERIOD_PERIODS = 200  # control periods per measured run


def period_scenarios() -> dict:
    """The per-period runs' SimConfig by scenario name (n = 30)."""
    from modquad_sim.disturbances import Disturbances, GustParams, Payload

    windy = Disturbances(
        wind_force=(1.5, -0.5, 0.0),
        gust=GustParams(force_std=(1.0, 1.0, 0.3), torque_std=(0.05, 0.05, 0.02)),
        payload=Payload(1.5, (0.01, 0.01, 0.02), time=0.5),
    )
    return {
        "calm": SimConfig(initial_position=(0.0, 0.0, 50.0)),
        "wind+gusts+payload": SimConfig(initial_position=(0.0, 0.0, 50.0), disturbances=windy),
    }


def period_child(runs: int) -> None:
    """Print JSON {scenario: [CPU us per control period of each run]} for this process's
    modquad_sim (the tree on PYTHONPATH).
    """
    import json

    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")  # as the nodes run (node_main)
    structure = block(load_inventory("case1"), 6)
    rng = np.random.default_rng(7)
    hover = hover_command(structure)
    commands = [hover + 0.01 * rng.standard_normal(hover.shape) for _ in range(PERIOD_PERIODS)]
    out = {}
    for name, config in period_scenarios().items():
        samples = []
        for run in range(runs + 1):  # the first run warms up (imports, caches)
            sim = Simulator(structure, config, np.random.default_rng(run))
            cpu = time.process_time()
            for command in commands:
                sim.set_command(command, sim.time_ns)
                sim.advance(10_000_000)
                sim.state, sim.available_max_thrusts, sim.health, sim.measure()
            if run:
                samples.append((time.process_time() - cpu) / PERIOD_PERIODS * 1e6)
        out[name] = samples
    print(json.dumps(out))


def period(baseline: str | None, runs: int, rounds: int = 3) -> None:
    """CPU per control period of this tree's simulator core (and of ``baseline``'s), in turns."""
    import json
    import subprocess

    trees = {"this tree": REPO}
    if baseline:
        trees["baseline"] = Path(baseline).resolve()
    samples: dict = {t: {} for t in trees}
    loads = [os.getloadavg()[0]]
    for _ in range(rounds):
        for label, tree in trees.items():
            paths = [str(tree / "src" / p) for p in ("modquad_sim", "modquad_common")]
            env = dict(
                os.environ, PYTHONPATH=os.pathsep.join([*paths, os.environ.get("PYTHONPATH", "")])
            )
            child = subprocess.run(
                [sys.executable, str(Path(__file__).resolve()), "--period-child", str(runs)],
                env=env,
                capture_output=True,
                text=True,
                check=True,
                timeout=600,
                cwd=tree,
            )
            for name, values in json.loads(child.stdout.splitlines()[-1]).items():
                samples[label].setdefault(name, []).extend(values)
            loads.append(os.getloadavg()[0])
    print(
        f"period: simulator core per 100 Hz control period, n = 30 (set_command, advance 10 ms "
        f"at 1 kHz, state, availability, measure); CPU us, median of {rounds} x {runs} runs of "
        f"{PERIOD_PERIODS} periods; 1-min load {min(loads):.2f}-{max(loads):.2f}"
    )
    for label, tree in trees.items():
        print(f"  {label} ({tree}):")
        for name, values in samples[label].items():
            text = (
                f"    {name:19s} {statistics.median(values):6.1f} us "
                f"(runs {min(values):.1f}-{max(values):.1f})"
            )
            if label != "this tree":
                ratio = statistics.median(samples["this tree"][name]) / statistics.median(values)
                text += f"; this tree / baseline = {ratio:.3f}"
            print(text)


def option(name: str, default: str | None = None) -> str | None:
    """The value after ``name`` on the command line, or ``default``."""
    if name in sys.argv[:-1]:
        return sys.argv[sys.argv.index(name) + 1]
    return default


# ------------------------------------------------------------------ per-message profile
def stage_us(function, number: int = 500) -> float:
    """Best of 3 mean times of ``function()``, us."""
    return min(timeit.repeat(function, number=number, repeat=3)) / number * 1e6


def with_out(function, *args, out=None):
    """``function(*args, out=out)`` where the builder takes ``out`` (refill in place), else
    ``function(*args)``: the same profile measures a checkout before and after that change.
    """
    import inspect

    if out is not None and "out" in inspect.signature(function).parameters:
        return function(*args, out=out)
    return function(*args)


def loop_profile() -> None:
    """What one control period costs per stage in each node of the lockstep pair (case1,
    n = 30, hover), measured in this process as the nodes call it: the cores, the message
    builders and parsers, rclpy's serialisation (Python <-> C conversion + CDR) and a publish
    with no subscriber. What these stages do not account for is the executor, rcl and DDS.
    """
    try:
        import rclpy
        from rclpy.serialization import deserialize_message, serialize_message
    except ImportError as error:
        print(f"profile: skipped ({error}); source ros2_ws/env.sh first")
        return
    from nav_msgs.msg import Odometry

    from modquad_common.ros.messages import module_command_array, time_msg
    from modquad_ctrl import conversions as cc
    from modquad_ctrl.controller import Controller, ControlParams, Gains
    from modquad_ctrl.fault_tolerant import updated_availability
    from modquad_ctrl.trajectories import make_trajectory
    from modquad_msgs.msg import ModuleCommandArray, ModuleStateArray
    from modquad_sim import conversions as sc

    structure = block(load_inventory("case1"), 6)
    sim = Simulator(
        structure, SimConfig(initial_position=(0.0, 0.0, 1.0)), np.random.default_rng(0)
    )
    command = hover_command(structure)
    sim.set_command(command, sim.time_ns)
    controller = Controller(ControlParams.from_structure(structure), Gains())
    reference = make_trajectory("hover", 1.0).sample(0.0)
    body = sim.params.body
    ns = sim.time_ns

    def advance():
        sim.set_command(command, sim.time_ns)
        sim.advance(10_000_000)

    odom = sc.odometry_msg(sim.measure(), ns, "world", "structure", sim.config.noise)
    truth = sc.odometry_msg(sim.state.body, ns, "world", "structure")
    states = sc.module_states_msg(
        sim.state.actuators, sim.available_max_thrusts, sim.health, ns, "s", "structure"
    )
    markers = sc.thrust_markers_msg(
        sim.state.body, body.positions, sim.module_forces(), body.max_thrusts, ns, "world", 0.01
    )
    cmd = module_command_array(command, "s", time_msg(ns), "structure")
    state = cc.state_from_odometry(odom)
    output = controller.step(state, reference, 0.01)
    wrench = cc.wrench_msg(output.wrench, odom.header.stamp, "structure")
    ref = cc.reference_msg(reference, odom.header.stamp, "world")
    availability = [None]

    def availability_update():
        availability[0] = updated_availability(
            availability[0],
            np.asarray(states.available_max_thrust, dtype=np.float64),
            np.asarray(states.health, dtype=np.int64),
            np.column_stack((states.tilt, states.twist, states.thrust)),
        )

    rclpy.init()
    node = rclpy.create_node("bench_profile")
    publishers = {
        t: node.create_publisher(t, f"bench_profile_{t.__name__.lower()}", 10)
        for t in (Odometry, ModuleStateArray, ModuleCommandArray)
    }
    simulator = {
        "sim.advance (10 RK4 steps, core)": advance,
        "take /module_commands (deserialise)": lambda: deserialize_message(
            serialize_message(cmd), ModuleCommandArray
        ),
        "command_from_msg": lambda: sc.command_from_msg(cmd, "s", structure.n),
        "/odom: measure + odometry_msg": lambda: with_out(
            sc.odometry_msg, sim.measure(), ns, "world", "structure", sim.config.noise, out=odom
        ),
        "/ground_truth/odom: odometry_msg": lambda: with_out(
            sc.odometry_msg, sim.state.body, ns, "world", "structure", out=truth
        ),
        "/module_states: module_states_msg": lambda: with_out(
            sc.module_states_msg,
            sim.state.actuators,
            sim.available_max_thrusts,
            sim.health,
            ns,
            "s",
            "structure",
            out=states,
        ),
        "publish /odom, /ground_truth/odom (no subscriber)": lambda: (
            publishers[Odometry].publish(odom),
            publishers[Odometry].publish(truth),
        ),
        "publish /module_states (no subscriber)": lambda: publishers[ModuleStateArray].publish(
            states
        ),
        "/structure_markers build / 10 (10 Hz of 100 Hz)": lambda: with_out(
            sc.thrust_markers_msg,
            sim.state.body,
            body.positions,
            sim.module_forces(),
            body.max_thrusts,
            ns,
            "world",
            0.01,
            out=markers,
        ),
        "/structure_markers serialise / 10": lambda: serialize_message(markers),
    }
    control = {
        "take /odom (deserialise)": lambda: deserialize_message(serialize_message(odom), Odometry),
        "take /module_states (deserialise)": lambda: deserialize_message(
            serialize_message(states), ModuleStateArray
        ),
        "updated_availability (unchanged)": availability_update,
        "state_from_odometry": lambda: cc.state_from_odometry(odom),
        "controller.step (core: control + allocation)": lambda: controller.step(
            state, reference, 0.01
        ),
        "module_command_array + wrench_msg + reference_msg": lambda: (
            module_command_array(output.command, "s", odom.header.stamp, "structure"),
            cc.wrench_msg(output.wrench, odom.header.stamp, "structure"),
            cc.reference_msg(reference, odom.header.stamp, "world"),
        ),
        "publish /module_commands (no subscriber)": lambda: publishers[ModuleCommandArray].publish(
            cmd
        ),
        "serialise /wrench_cmd + /reference": lambda: (
            serialize_message(wrench),
            serialize_message(ref),
        ),
    }
    print(
        "profile: one control period per stage, us "
        f"(this process; 1-min load {os.getloadavg()[0]:.2f})"
    )
    for label, stages in (("simulator_node", simulator), ("controller_node", control)):
        total = 0.0
        for name, function in stages.items():
            us = stage_us(function, 50 if "markers" in name else 500)
            us = us / 10 if "/ 10" in name else us
            total += us
            print(f"  {label:15s} {name:52s} {us:8.1f}")
        print(f"  {label:15s} {'sum':52s} {total:8.1f}")
    node.destroy_node()
    rclpy.shutdown()
    print(
        "  deserialise rows include the serialisation of the sample (rclpy has no take-only call)"
    )


# ------------------------------------------------------------------ the ROS loop
#: Node processes of the loop benchmarks: (package, executable, params files in share/).
LOOP_NODES = {
    "simulator_node": (
        "modquad_sim",
        "simulator_node",
        [("modquad_bringup", "config/control.yaml"), ("modquad_sim", "config/simulator.yaml")],
    ),
    "controller_node": (
        "modquad_ctrl",
        "controller_node",
        [("modquad_bringup", "config/control.yaml"), ("modquad_ctrl", "config/controller.yaml")],
    ),
    "planner_node": ("modquad_opt", "planner_node", [("modquad_opt", "config/planner.yaml")]),
    "recorder": ("modquad_sim", "recorder", []),
}
#: Topics published once per control period in lockstep (the recorder must keep each of them).
PER_PERIOD_TOPICS = (
    "/odom",
    "/ground_truth/odom",
    "/module_states",
    "/module_commands",
    "/wrench_cmd",
    "/reference",
)
LOOP_RUNS = 3
LOOP_SECONDS = 5.0  # s (wall) of each measured window
LOOP_WARMUP = 1.0  # s of sim time flown before the window opens


def prefix_path(relative: str, env: dict | None = None) -> Path:
    """``<prefix>/relative`` for the first AMENT_PREFIX_PATH prefix that has it (of ``env``,
    default this process's environment): the sourced workspace's install.
    """
    prefixes = (os.environ if env is None else env).get("AMENT_PREFIX_PATH", "")
    for prefix in prefixes.split(os.pathsep):
        if prefix and (Path(prefix) / relative).exists():
            return Path(prefix) / relative
    raise FileNotFoundError(f"{relative} not found on AMENT_PREFIX_PATH (source env.sh)")


def workspace_env(workspace: str | None) -> dict:
    """The environment of a bootstrapped workspace (its ``env.sh`` sourced in bash), or this
    process's own for None: the nodes of one run all come from one workspace.
    """
    import subprocess

    if workspace is None:
        return dict(os.environ)
    env_sh = Path(workspace).resolve() / "env.sh"
    dump = subprocess.run(
        ["bash", "-c", f'source "{env_sh}" >/dev/null && env -0'],
        capture_output=True,
        check=True,
        timeout=60,
    ).stdout
    pairs = (item.partition("=") for item in dump.decode().split("\0") if "=" in item)
    env = {key: value for key, _, value in pairs}
    env["ROS_DOMAIN_ID"] = os.environ["ROS_DOMAIN_ID"]
    return env


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far, s (/proc/<pid>/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class LoopProcess:
    """One installed node of LOOP_NODES as a process, output in a log file."""

    def __init__(self, name: str, tmp: Path, overrides: dict, env: dict) -> None:
        """Start node ``name`` of LOOP_NODES with ``env`` (its workspace's environment)."""
        import subprocess

        import yaml

        package, executable, configs = LOOP_NODES[name]
        args = []
        for config_package, relative in configs:
            args += [
                "--params-file",
                str(prefix_path(f"share/{config_package}/{relative}", env)),
            ]
        if overrides:
            override_file = tmp / f"{name}_overrides.yaml"
            override_file.write_text(yaml.safe_dump({name: {"ros__parameters": overrides}}))
            args += ["--params-file", str(override_file)]
        self.name, self.log_path = name, tmp / f"{name}.log"
        self._log = open(self.log_path, "w")
        command = [str(prefix_path(f"lib/{package}/{executable}", env)), "--ros-args", *args]
        profile_dir = os.environ.get("MODQUAD_BENCH_PROFILE")
        if profile_dir:  # cProfile each node: the profile summary of the loop
            command = [sys.executable, "-m", "cProfile", "-o", f"{profile_dir}/{name}.prof"]
            command += [str(prefix_path(f"lib/{package}/{executable}", env)), "--ros-args", *args]
        self.process = subprocess.Popen(
            command,
            env=env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def cpu(self) -> float:
        return cpu_seconds(self.process.pid)

    def stop(self) -> int:
        import signal
        import subprocess

        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(15.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(5.0)
        self._log.close()
        return self.process.returncode


def loop_run(
    tmp: Path, nodes: tuple[str, ...], workspace: dict, executor: str | None, structure
) -> dict:
    """Fly the structure with ``nodes`` in lockstep for LOOP_SECONDS of wall time after
    LOOP_WARMUP of sim time; a probe follows /clock. Returns the real-time factor, each node's
    CPU (cores used in the window) and, with the recorder, its bag.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from sim_helpers import spin_until, structure_msg

    from modquad_common.ros.qos import LATCHED_QOS
    from modquad_msgs.msg import FlightStructure as FlightStructureMsg

    env = dict(workspace, PYTHONUNBUFFERED="1")
    if executor is not None:
        env["MODQUAD_EXECUTOR"] = executor
    bag = tmp / "bag"
    overrides = {
        "simulator_node": {"time_mode": "lockstep"},
        "controller_node": {"trajectory": "hover"},
        "recorder": {"output": str(bag)},
    }
    if "planner_node" not in nodes:  # the pair: a pure hover at the start point, 1 m up
        overrides["simulator_node"]["initial_position"] = [0.0, 0.0, 1.0]
    procs = [LoopProcess(name, tmp, overrides.get(name, {}), env) for name in nodes]
    context = rclpy.Context()
    rclpy.init(context=context)
    probe = rclpy.create_node("bench_loop_probe", context=context)
    spin = SingleThreadedExecutor(context=context)
    spin.add_node(probe)
    sim_ns = [0]
    probe.create_subscription(
        Clock,
        "clock",
        lambda msg: sim_ns.__setitem__(0, msg.clock.sec * 1_000_000_000 + msg.clock.nanosec),
        100,
    )
    result: dict = {}
    try:
        if "planner_node" in nodes:  # as run_flight.sh: the planner publishes /flight_structure
            import subprocess

            plan = subprocess.run(
                [str(prefix_path("lib/modquad_opt/modquad-plan", env)), "--service", "case1"]
                + ["--quiet", "--output", str(tmp / "plan.json")],
                env=env,
                capture_output=True,
                text=True,
                timeout=120,
            )
            if plan.returncode != 0:
                raise RuntimeError(f"modquad-plan failed: {plan.stderr}")
        else:
            publisher = probe.create_publisher(FlightStructureMsg, "flight_structure", LATCHED_QOS)
            publisher.publish(structure_msg(structure, "bench"))
        warm = round(LOOP_WARMUP * 1e9)
        if not spin_until(spin, lambda: sim_ns[0] >= warm, 60.0):
            logs = "\n".join(p.log_path.read_text()[-2000:] for p in procs)
            raise RuntimeError(f"the loop did not fly {LOOP_WARMUP} s of sim time:\n{logs}")
        sim0, wall0, cpu0 = sim_ns[0], time.monotonic(), [p.cpu() for p in procs]
        spin_until(spin, lambda: False, LOOP_SECONDS)
        sim1, wall1, cpu1 = sim_ns[0], time.monotonic(), [p.cpu() for p in procs]
        wall = wall1 - wall0
        result = {
            "rtf": (sim1 - sim0) * 1e-9 / wall,
            "cpu": {p.name: (b - a) / wall for p, a, b in zip(procs, cpu0, cpu1, strict=True)},
        }
    finally:
        spin.shutdown()
        probe.destroy_node()
        rclpy.shutdown(context=context)
        codes = {p.name: p.stop() for p in reversed(procs)}
    if any(codes.values()):
        raise RuntimeError(f"a node exited non-zero: {codes}")
    if "recorder" in nodes:
        result["gaps"] = bag_gaps(bag)
    return result


def bag_gaps(bag: Path) -> dict[str, tuple[int, int]]:
    """``{topic: (messages with distinct stamps, control periods missing between the first
    and the last)}`` for the per-period topics of a lockstep bag.
    """
    from modquad_sim.bag_io import cdr_stamp_ns, open_bag

    period = 10_000_000  # ns, the shipped control.yaml rate (100 Hz)
    gaps = {}
    with open_bag(bag) as reader:
        for topic in PER_PERIOD_TOPICS:
            connections = [c for c in reader.connections if c.topic == topic]
            stamps = sorted(
                {cdr_stamp_ns(raw) for _, _, raw in reader.messages(connections=connections)}
            )
            expected = (stamps[-1] - stamps[0]) // period + 1 if stamps else 0
            gaps[topic] = (len(stamps), expected - len(stamps))
    return gaps


def loop(configs: list[tuple[str | None, str | None]], rounds: int = LOOP_RUNS) -> None:
    """The simulator + controller pair and the 4-node flight over DDS for each (workspace,
    MODQUAD_EXECUTOR) configuration (None: the sourced workspace / the nodes' default), in
    ``rounds`` rounds; the configurations take turns within each round, so a changing machine
    load hits them alike.
    """
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    try:
        import rclpy  # noqa: F401
    except ImportError as error:
        print(f"loop: skipped ({error}); source ros2_ws/env.sh first")
        return
    structure = block(load_inventory("case1"), 6)
    setups = {
        "pair (simulator + controller)": ("simulator_node", "controller_node"),
        "4-node flight (+ planner, recorder)": (
            "planner_node",
            "simulator_node",
            "controller_node",
            "recorder",
        ),
    }
    only = option("--setup")  # one of the two setups, by the start of its label
    if only is not None:
        prefix = {"pair": "pair", "flight": "4-node"}[only]
        setups = {label: nodes for label, nodes in setups.items() if label.startswith(prefix)}
    workspaces = list(dict.fromkeys(w for w, _ in configs))
    envs = {w: workspace_env(w) for w in workspaces}
    print(
        f"loop: lockstep 100 Hz, case1 (n = {structure.n}), hover; {rounds} rounds, "
        f"one window of {LOOP_SECONDS:g} s wall per configuration and round (medians)"
    )
    for w in workspaces:
        print(f"  workspace {w or '(sourced)'}: {prefix_path('share/modquad_sim', envs[w])}")
    for label, nodes in setups.items():
        runs: dict = {c: [] for c in configs}
        loads = []
        for _ in range(rounds):
            for w, e in configs:
                loads.append(os.getloadavg()[0])
                with tempfile.TemporaryDirectory() as tmp:
                    runs[(w, e)].append(loop_run(Path(tmp), nodes, envs[w], e, structure))
        loads.append(os.getloadavg()[0])
        print(f"  {label}: 1-min load {min(loads):.2f}-{max(loads):.2f}")
        for (w, e), results in runs.items():
            rtfs = sorted(r["rtf"] for r in results)
            rtf = statistics.median(rtfs)
            cpu = {n: statistics.median(r["cpu"][n] for r in results) for n in nodes}
            cpu_text = ", ".join(f"{n} {c:.2f}" for n, c in cpu.items())
            print(
                f"    {w or '(sourced)'} executor {e or 'default'}: {rtf:5.2f}x real time "
                f"(runs {rtfs[0]:.2f}-{rtfs[-1]:.2f}); CPU cores {sum(cpu.values()):.2f} "
                f"({cpu_text}); CPU s per sim s {sum(cpu.values()) / rtf:.3f}"
            )
            if "gaps" in results[0]:
                fewest = {t: min(r["gaps"][t][0] for r in results) for t in PER_PERIOD_TOPICS}
                missing = max(sum(m for _, m in r["gaps"].values()) for r in results)
                print(
                    f"      bag: {missing} control periods missing (worst run); stamps per "
                    "topic (fewest): " + ", ".join(f"{t} {c}" for t, c in fewest.items())
                )


def configs_argument() -> list[tuple[str | None, str | None]]:
    """``--configs WS[:EXECUTOR],...``: the workspaces (directories with env.sh; "" = the sourced
    one) and MODQUAD_EXECUTOR values to compare; default: the sourced workspace as it is.
    """
    for i, arg in enumerate(sys.argv):
        if arg == "--configs" and i + 1 < len(sys.argv):
            pairs = (item.partition(":") for item in sys.argv[i + 1].split(","))
            return [(w or None, e or None) for w, _, e in pairs]
    return [(None, None)]


if __name__ == "__main__":
    if "--period-child" in sys.argv:
        period_child(int(option("--period-child", "5") or 5))
        sys.exit(0)
    if "--period" in sys.argv:
        period(option("--baseline"), int(option("--period-runs", "5") or 5))
        sys.exit(0)
    if "--profile" in sys.argv:
        loop_profile()
        sys.exit(0)
    if "--loop-only" not in sys.argv:
        core()
    if "--core-only" not in sys.argv and "--loop-only" not in sys.argv:
        node()
    if "--core-only" not in sys.argv:
        loop(configs_argument(), int(option("--rounds", str(LOOP_RUNS)) or LOOP_RUNS))
