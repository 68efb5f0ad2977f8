"""The lockstep simulator + controller pair flies bit-identically on either executor.

The installed simulator_node and controller_node fly case1 (30 modules, a 5 x 6 block) from the
ground along ``six_dof`` in lockstep, once with both on rclpy's SingleThreadedExecutor and once on
the EventsExecutor the nodes use by default (``MODQUAD_EXECUTOR``, modquad_common.ros.executors).
Every /ground_truth/odom and /module_commands of the first control periods must be the same bit
for bit: the executor changes when callbacks run, never what they compute. Waits have wall-clock
deadlines; nothing here asserts a speed (that is benchmarks/bench_sim.py).
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

pytestmark = pytest.mark.ros
rclpy = pytest.importorskip("rclpy")
pytest.importorskip("modquad_msgs.msg")

from nav_msgs.msg import Odometry  # noqa: E402
from sim_helpers import share_file, structure_msg  # noqa: E402

from modquad_common.inventory import load_inventory  # noqa: E402
from modquad_common.ros.executors import EXECUTOR_ENV  # noqa: E402
from modquad_common.ros.qos import LATCHED_QOS  # noqa: E402
from modquad_common.structure import FlightStructure  # noqa: E402
from modquad_msgs.msg import FlightStructure as FlightStructureMsg  # noqa: E402
from modquad_msgs.msg import ModuleCommandArray  # noqa: E402

PERIODS = 300  # control periods compared (3 s of sim time at 100 Hz): take-off and manoeuvre
PERIOD_NS = 10_000_000
START_TIMEOUT = 20.0  # s wall for the nodes to come up
FLIGHT_TIMEOUT = 120.0  # s wall for PERIODS periods even on a loaded machine
QUEUE = 5000  # the listener keeps every message of the compared periods


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def case1_block() -> FlightStructure:
    modules = load_inventory("case1")
    cells = np.array([[i % 6, i // 6] for i in range(len(modules))])
    return FlightStructure(tuple(modules), cells, 0.4)


def params_file(tmp_path, name: str, node: str, values: dict) -> str:
    path = tmp_path / f"{name}_{node}.yaml"
    path.write_text(yaml.safe_dump({node: {"ros__parameters": values}}))
    return str(path)


#: node -> (package, its params file in share/); every node also loads the shared control.yaml
NODES = {
    "simulator_node": ("modquad_sim", "config/simulator.yaml"),
    "controller_node": ("modquad_ctrl", "config/controller.yaml"),
}
SIM_VALUES = {"time_mode": "lockstep", "seed": 7, "marker_rate": 0.0}
CTRL_VALUES = {"trajectory": "six_dof"}


def start_node(start_executable, tmp_path, node: str, executor: str, values: dict):
    """The installed ``node`` with the shipped params files, ``values`` and ``executor``."""
    package, config = NODES[node]
    files = [
        share_file("modquad_bringup", "config/control.yaml"),
        share_file(package, config),
        params_file(tmp_path, executor, node, values),
    ]
    args = [arg for path in files for arg in ("--params-file", str(path))]
    return start_executable(package, node, "--ros-args", *args, extra_env={EXECUTOR_ENV: executor})


def fly(ros, start_executable, tmp_path, executor: str) -> tuple[np.ndarray, np.ndarray]:
    """(true states (PERIODS, 13) as published, commands (PERIODS, 3 n)) by stamp, of one
    lockstep flight with both nodes on ``executor``.
    """
    sim = start_node(start_executable, tmp_path, "simulator_node", executor, SIM_VALUES)
    ctrl = start_node(start_executable, tmp_path, "controller_node", executor, CTRL_VALUES)
    for process, text in ((sim, "simulator ready"), (ctrl, "controller ready")):
        assert process.wait_for_output(text, START_TIMEOUT), process.output()
    truth: dict[int, list[float]] = {}
    commands: dict[int, list[float]] = {}

    def on_truth(msg: Odometry) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        v, w = msg.twist.twist.linear, msg.twist.twist.angular
        truth[stamp_ns(msg.header.stamp)] = [p.x, p.y, p.z, q.x, q.y, q.z, q.w]
        truth[stamp_ns(msg.header.stamp)] += [v.x, v.y, v.z, w.x, w.y, w.z]

    def on_command(msg: ModuleCommandArray) -> None:
        commands[stamp_ns(msg.header.stamp)] = [*msg.tilt, *msg.twist, *msg.thrust]

    node = ros.node
    subscriptions = [
        node.create_subscription(Odometry, "ground_truth/odom", on_truth, QUEUE),
        node.create_subscription(ModuleCommandArray, "module_commands", on_command, QUEUE),
    ]
    publisher = node.create_publisher(FlightStructureMsg, "flight_structure", LATCHED_QOS)
    try:
        publisher.publish(structure_msg(case1_block(), f"case1-{executor}"))
        stamps = [k * PERIOD_NS for k in range(PERIODS)]
        done = ros.spin_until(
            lambda: all(s in truth and s in commands for s in stamps), FLIGHT_TIMEOUT
        )
        missing = [s for s in stamps if s not in truth or s not in commands][:5]
        assert done, f"{executor}: periods missing {missing}\n{sim.output()[-2000:]}"
        return np.array([truth[s] for s in stamps]), np.array([commands[s] for s in stamps])
    finally:
        for subscription in subscriptions:
            node.destroy_subscription(subscription)
        node.destroy_publisher(publisher)
        for process in (ctrl, sim):
            assert process.stop() == 0, process.output()


@pytest.mark.slow
@pytest.mark.timeout(360)
def test_the_pair_flies_bit_identically_on_the_events_and_the_single_threaded_executor(
    ros, start_executable, tmp_path
):
    truth_single, commands_single = fly(ros, start_executable, tmp_path, "single_threaded")
    truth_events, commands_events = fly(ros, start_executable, tmp_path, "events")
    np.testing.assert_array_equal(truth_events, truth_single)
    np.testing.assert_array_equal(commands_events, commands_single)
    # it really flew: lifted off the ground and turned (six_dof moves every axis)
    assert truth_single[-1, 2] > 0.1
    assert np.ptp(truth_single[:, 3:7], axis=0).max() > 1e-3
    assert np.ptp(commands_single, axis=0).max() > 1.0
