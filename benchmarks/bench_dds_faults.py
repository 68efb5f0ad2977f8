"""Module faults over DDS, at take-off and mid-manoeuvre on the aggressive reference (issue 15).

    source ros2_ws/env.sh && nice -n 10 python benchmarks/bench_dds_faults.py
        [--factors 0.7 1.0] [--duration 14] [--priority weight_first|torque_first]

The installed simulator_node and controller_node in lockstep (the shipped YAMLs; controller on
use_sim_time, trajectory six_dof with the study's aggressive attitude sinusoids 20/20/40 deg at
2/2.5/3 s), DDS on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, ROS_DOMAIN_ID from the
environment). Structure: case1's default-optimizer layout (seed 1), max thrusts x ``--factors``,
from the ground, noise seed 3. Flights (fixed before the first run): no fault, then module m01
dead / weak at 50 % / stuck, struck at take-off (0.3 s: lifting off) or mid-manoeuvre (8 s),
scripted with the simulator's ``faults`` parameter.

Per flight, from what was recorded on DDS: the commands above the available max thrust of the
/module_states *with the same stamp* (the availability each command answers; a STUCK module's
command is ignored by the simulator and not counted), of all commands so paired; the lift-off
time (ground truth z above 0.05 m); the statuses seen on ~/status; the position RMS against the
requested reference from 5 s (take-off faults) or 1 s after the fault to the end; the largest
attitude error in that window (against the requested reference); the *recovery*: the first time
after the fault from which the ground-truth position stays within 10 mm of the fault-free
flight's (lockstep is deterministic, so that flight is the reference) and the largest distance
from it after the fault; and the wall time.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))

from nav_msgs.msg import Odometry  # noqa: E402
import rclpy  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import String  # noqa: E402
import yaml  # noqa: E402

from modquad_bringup.evaluation.study import AGGRESSIVE, with_max_thrust_factor  # noqa: E402
from modquad_common.inventory import load_inventory  # noqa: E402
from modquad_common.ros.messages import time_msg  # noqa: E402
from modquad_common.ros.structure_msgs import flight_structure_msg  # noqa: E402
from modquad_ctrl.priority import DEFAULT_PRIORITY, PRIORITY_ORDERS  # noqa: E402
from modquad_msgs.msg import FlightStructure as FlightStructureMsg  # noqa: E402
from modquad_msgs.msg import ModuleCommandArray, ModuleStateArray  # noqa: E402
from modquad_opt.planner import plan, PlannerSettings  # noqa: E402
from modquad_sim.metrics import quaternion_angle  # noqa: E402

NS = 1_000_000_000
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
FAULT_TIMES = {"take-off": 0.3, "mid-manoeuvre": 8.0}
RECOVERY_BAND = 0.01  # m
WALL_LIMIT = 900.0  # s per flight


def _executable(package: str, name: str) -> str:
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / "lib" / package / name
        if prefix and candidate.is_file():
            return str(candidate)
    raise SystemExit(f"{package}/{name} is not installed: run bash ros2_ws/bootstrap.sh")


def _share(package: str, name: str) -> str:
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / "share" / package / "config" / name
        if prefix and candidate.is_file():
            return str(candidate)
    raise SystemExit(f"share/{package}/config/{name} is not installed")


def _stamp(msg) -> int:
    return msg.header.stamp.sec * NS + msg.header.stamp.nanosec


class Flight:
    """One lockstep flight: the two nodes as processes, what they published."""

    def __init__(self, node, workdir: Path, faults: list[str], priority: str) -> None:
        self.node = node
        self.truth: dict[int, Odometry] = {}
        self.commands: dict[int, ModuleCommandArray] = {}
        self.states: dict[int, ModuleStateArray] = {}
        self.statuses: list[str] = []
        self.subscriptions = [
            node.create_subscription(
                Odometry, "ground_truth/odom", lambda m: self.truth.__setitem__(_stamp(m), m), 2000
            ),
            node.create_subscription(
                ModuleCommandArray,
                "module_commands",
                lambda m: self.commands.__setitem__(_stamp(m), m),
                2000,
            ),
            node.create_subscription(
                ModuleStateArray,
                "module_states",
                lambda m: self.states.__setitem__(_stamp(m), m),
                2000,
            ),
            node.create_subscription(
                String, "controller_node/status", lambda m: self.statuses.append(m.data), LATCHED
            ),
        ]
        values = {
            "simulator_node": {
                "ros__parameters": {
                    "time_mode": "lockstep",
                    "marker_rate": 0.0,
                    "seed": 3,
                    "faults": faults or [""],
                }
            },
            "controller_node": {
                "ros__parameters": {
                    "trajectory": "six_dof",
                    "attitude_amplitude": [20.0, 20.0, 40.0],
                    "attitude_period": [2.0, 2.5, 3.0],
                    "use_sim_time": True,
                    "allocation_priority": priority,
                }
            },
        }
        overrides = workdir / "overrides.yaml"
        overrides.write_text(yaml.safe_dump(values))
        control = _share("modquad_bringup", "control.yaml")
        self.processes = []
        for package, name, config in (
            ("modquad_sim", "simulator_node", "simulator.yaml"),
            ("modquad_ctrl", "controller_node", "controller.yaml"),
        ):
            log = open(workdir / f"{name}.log", "w")  # noqa: SIM115 -- closed in stop()
            command = [
                _executable(package, name),
                "--ros-args",
                "--params-file",
                control,
                "--params-file",
                _share(package, config),
                "--params-file",
                str(overrides),
            ]
            process = subprocess.Popen(
                command, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
            )
            self.processes.append((process, log))

    def sim_time(self) -> float:
        return max(self.truth, default=0) / NS

    def stop(self) -> None:
        for process, _ in self.processes:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        for process, log in self.processes:
            try:
                process.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            log.close()
        for sub in self.subscriptions:
            self.node.destroy_subscription(sub)


def fly(node, executor, structure, faults, duration, priority, publisher) -> tuple[Flight, float]:
    with tempfile.TemporaryDirectory(prefix="modquad_dds_faults_") as tmp:
        flight = Flight(node, Path(tmp), faults, priority)
        start = time.perf_counter()
        try:
            msg = flight_structure_msg(
                structure,
                time_msg(0),
                f"case1-{len(faults)}-{time.monotonic_ns()}",
                fitness=0.0,
                condition_number=0.0,
                smallest_singular_value=0.0,
                hover_thrust_margin=0.0,
            )
            publisher.publish(msg)
            while flight.sim_time() < duration:
                executor.spin_once(timeout_sec=0.05)
                if time.perf_counter() - start > WALL_LIMIT:
                    raise SystemExit(f"flight stalled at {flight.sim_time():.2f} s of sim time")
            wall = time.perf_counter() - start
            end = time.perf_counter() + 2.0
            while time.perf_counter() < end:  # the last messages in flight
                executor.spin_once(timeout_sec=0.05)
        finally:
            flight.stop()
    return flight, wall


def report(
    label: str, flight: Flight, baseline: Flight | None, fault_time, wall, duration: float
) -> str:
    end = round(duration * NS)
    over = paired = 0
    for stamp, command in flight.commands.items():
        if stamp > end:
            continue
        state = flight.states.get(stamp)
        if state is None:
            continue
        paired += 1
        driven = np.array(state.health) != ModuleStateArray.STUCK
        limit = np.array(state.available_max_thrust)[driven] + 1e-6
        over += int(np.any(np.array(command.thrust)[driven] > limit))
    stamps = np.array(sorted(s for s in flight.truth if s <= end))
    t = stamps / NS
    rows = [flight.truth[s] for s in stamps]
    pose = [m.pose.pose for m in rows]
    p = np.array([[x.position.x, x.position.y, x.position.z] for x in pose])
    q = np.array(
        [[x.orientation.w, x.orientation.x, x.orientation.y, x.orientation.z] for x in pose]
    )
    references = [AGGRESSIVE.sample(float(time)) for time in t]
    e = np.linalg.norm(p - np.array([r.position for r in references]), axis=1)
    a = quaternion_angle(q, np.array([r.quaternion for r in references]))
    lift = t[np.argmax(p[:, 2] > 0.05)] if np.any(p[:, 2] > 0.05) else None
    start = 5.0 if fault_time is None or fault_time < 5.0 else fault_time + 1.0
    window = t >= start - 1e-9
    recovery, peak = "-", ""
    if baseline is not None and fault_time is not None:
        common = [s for s in stamps if s in baseline.truth and s >= round(fault_time * NS)]
        gaps = [
            np.linalg.norm(
                p[np.searchsorted(stamps, s)]
                - [
                    baseline.truth[s].pose.pose.position.x,
                    baseline.truth[s].pose.pose.position.y,
                    baseline.truth[s].pose.pose.position.z,
                ]
            )
            for s in common
        ]
        peak = f"; peak off the fault-free flight {max(gaps, default=0.0) * 1e3:.1f} mm"
        off = [k for k, gap in enumerate(gaps) if gap > RECOVERY_BAND]
        if not off:
            recovery = "0.00 s"
        elif off[-1] + 1 < len(common):
            recovery = f"{common[off[-1] + 1] / NS - fault_time:.2f} s"
        else:
            recovery = "never"
    # allocation status and module health of each status line (the phase part left out)
    statuses = sorted({"; ".join(s.split("; ")[:2]) for s in flight.statuses})
    return (
        f"    {label:24s} over-limit {over} of {paired} paired commands; lift-off "
        f"{'never' if lift is None else f'{lift:.2f} s'}; pos RMS "
        f"{math.sqrt(np.mean(e[window] ** 2)) * 1e3:.1f} mm; max att "
        f"{math.degrees(a[window].max()):.2f} deg; recovery {recovery}{peak}; "
        f"statuses {statuses}; wall {wall:.0f} s"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--factors", type=float, nargs="+", default=[0.7, 1.0])
    parser.add_argument("--duration", type=float, default=14.0)
    parser.add_argument(
        "--priority", choices=tuple(PRIORITY_ORDERS), default=DEFAULT_PRIORITY.order
    )
    args = parser.parse_args(argv)
    wall, load = time.perf_counter(), os.getloadavg()[0]
    case1 = plan(load_inventory("case1"), PlannerSettings(seed=1)).structure
    rclpy.init()
    node = rclpy.create_node("bench_dds_faults")
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    publisher = node.create_publisher(FlightStructureMsg, "flight_structure", LATCHED)
    print(
        f"ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}, priority {args.priority}, "
        f"{args.duration:g} s of sim time per flight"
    )
    try:
        for factor in args.factors:
            structure = with_max_thrust_factor(case1, factor)
            print(f"  case1 default layout, max thrusts x {factor:g}")
            baseline, seconds = fly(
                node, executor, structure, [], args.duration, args.priority, publisher
            )
            print(report("none", baseline, None, None, seconds, args.duration))
            for when, at in FAULT_TIMES.items():
                for kind in ("dead", "weak", "stuck"):
                    spec = f"m01:{at}:{kind}" + (":0.5" if kind == "weak" else "")
                    flight, seconds = fly(
                        node, executor, structure, [spec], args.duration, args.priority,
                        publisher,
                    )  # fmt: skip
                    print(
                        report(f"{kind} at {when}", flight, baseline, at, seconds, args.duration)
                    )
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    usage = os.times()
    print(
        f"wall {time.perf_counter() - wall:.0f} s, CPU (this process and the nodes) "
        f"{usage.user + usage.system + usage.children_user + usage.children_system:.0f} s, "
        f"1-min load {load:.1f} at the start and {os.getloadavg()[0]:.1f} at the end"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
