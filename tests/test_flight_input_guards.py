"""Hostile topic input to simulator_node and controller_node over DDS (issue 7, items 1 and 8).

* A latched /flight_structure whose modules are each valid but whose total mass overflows (or
  whose module size makes J_S overflow) is refused at receipt with a reason: a simulator started
  after it comes up, serves ``reset`` and flies the next valid structure; a reset after it in
  flight keeps the structure being flown.
* One /module_commands stamped at the largest builtin_interfaces/Time is refused, so its thrust
  decays after ``command_timeout`` like any other command's; an /odom stamped so is refused by the
  controller (no command carries that stamp).
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
import yaml

pytestmark = pytest.mark.ros  # every test here talks DDS to installed nodes
rclpy = pytest.importorskip("rclpy")
pytest.importorskip("modquad_msgs.msg")

from builtin_interfaces.msg import Time  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sim_helpers import command_msg, share_file, structure_msg  # noqa: E402

from modquad_common.inventory import load_inventory  # noqa: E402
from modquad_common.stamps import DEFAULT_FUTURE_STAMP_TOLERANCE  # noqa: E402
from modquad_common.structure import FlightStructure  # noqa: E402
from modquad_msgs.msg import FlightStructure as FlightStructureMsg  # noqa: E402
from modquad_msgs.msg import ModuleCommandArray, ModuleStateArray  # noqa: E402

PLUS = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
START_TIMEOUT = 20.0  # s wall
#: Each module's mass finite, their sum (five modules) not: the issue's 1e308 kg case.
OVERFLOWING_MASS = sys.float_info.max / 2
#: A module size whose squared distances overflow J_S (the issue's 1e200 m case).
OVERFLOWING_SIZE = sys.float_info.max**0.5 * 10
#: The largest builtin_interfaces/Time sec (int32): a stamp 68 years ahead of any sim time.
LATEST_STAMP_SEC = 2**31 - 1
COMMAND_TIMEOUT = 0.5  # s of sim time: the shipped simulator.yaml


@pytest.fixture(scope="module")
def plus():
    return FlightStructure(load_inventory("five_equal"), PLUS, 0.4)


def overflowing_mass(structure) -> FlightStructureMsg:
    msg = structure_msg(structure, "huge-mass")
    for module in msg.modules:
        module.mass = OVERFLOWING_MASS
    return msg


def overflowing_size(structure) -> FlightStructureMsg:
    msg = structure_msg(structure, "huge-size")
    scale = OVERFLOWING_SIZE / msg.module_size
    msg.module_size = OVERFLOWING_SIZE
    for point in msg.positions:
        point.x, point.y, point.z = point.x * scale, point.y * scale, point.z * scale
    msg.total_inertia = []
    return msg


def _params(tmp_path, name: str, node: str, values: dict) -> str:
    path = tmp_path / name
    path.write_text(yaml.safe_dump({node: {"ros__parameters": values}}))
    return str(path)


def start_simulator(start_executable, tmp_path, **values):
    args = [
        "--ros-args",
        "--params-file",
        str(share_file("modquad_bringup", "config/control.yaml")),
        "--params-file",
        str(share_file("modquad_sim", "config/simulator.yaml")),
        "--params-file",
        _params(tmp_path, "sim.yaml", "simulator_node", {"marker_rate": 0.0, **values}),
    ]
    sim = start_executable("modquad_sim", "simulator_node", *args)
    assert sim.wait_for_output("simulator ready", START_TIMEOUT), sim.output()
    return sim


def reset(ros, timeout: float = 10.0):
    from std_srvs.srv import Trigger

    client = ros.node.create_client(Trigger, "/reset")
    try:
        return ros.call(client, Trigger.Request(), timeout)
    finally:
        ros.node.destroy_client(client)


def test_a_latched_overflowing_structure_never_stops_the_simulator(
    ros, start_executable, tmp_path, plus
):
    structure_pub = ros.node.create_publisher(FlightStructureMsg, "/flight_structure", LATCHED)
    states: list[ModuleStateArray] = []
    sub = ros.node.create_subscription(ModuleStateArray, "/module_states", states.append, 50)
    commands = ros.node.create_publisher(ModuleCommandArray, "/module_commands", 10)
    try:
        structure_pub.publish(overflowing_mass(plus))  # latched before the simulator exists
        sim = start_simulator(start_executable, tmp_path)
        assert sim.wait_for_output("rejected /flight_structure 'huge-mass'", START_TIMEOUT), (
            sim.output()
        )
        refused = reset(ros)
        assert not refused.success and "no structure" in refused.message
        assert sim.popen.poll() is None, sim.output()

        structure_pub.publish(structure_msg(plus, "plus"))
        assert ros.spin_until(
            lambda: any(s.structure_id == "plus" for s in states), START_TIMEOUT
        ), sim.output()
        commands.publish(
            command_msg(np.zeros((plus.n, 3)), "plus", states[-1].header.stamp)
        )  # now in flight
        assert sim.wait_for_output("flying structure 'plus'", START_TIMEOUT)

        structure_pub.publish(overflowing_size(plus))
        assert sim.wait_for_output("rejected /flight_structure 'huge-size'", START_TIMEOUT), (
            sim.output()
        )
        structure_pub.publish(overflowing_mass(plus))
        response = reset(ros)
        assert response.success and "'plus'" in response.message, response.message
        assert "takes effect on reset" not in sim.output()
        count = len(states)
        assert ros.spin_until(lambda: len(states) > count + 5, START_TIMEOUT), sim.output()
        assert {s.structure_id for s in states[count:]} == {"plus"}
        assert sim.popen.poll() is None and "Traceback" not in sim.output()
    finally:
        for entity in (structure_pub, commands):
            ros.node.destroy_publisher(entity)
        ros.node.destroy_subscription(sub)
    assert sim.stop() == 0, sim.output()


def test_a_command_stamped_in_the_far_future_is_not_held(ros, start_executable, tmp_path, plus):
    structure_pub = ros.node.create_publisher(FlightStructureMsg, "/flight_structure", LATCHED)
    commands = ros.node.create_publisher(ModuleCommandArray, "/module_commands", 10)
    states: list[ModuleStateArray] = []
    sub = ros.node.create_subscription(ModuleStateArray, "/module_states", states.append, 100)
    hover = np.zeros((plus.n, 3))
    hover[:, 2] = plus.masses * 9.81
    try:
        sim = start_simulator(
            start_executable,
            tmp_path,
            initial_position=[0.0, 0.0, 1000.0],
            command_timeout=COMMAND_TIMEOUT,
        )
        structure_pub.publish(structure_msg(plus, "plus"))
        assert ros.spin_until(lambda: bool(states), START_TIMEOUT), sim.output()
        # a normal command: applied
        commands.publish(command_msg(hover, "plus", states[-1].header.stamp))
        assert ros.spin_until(
            lambda: min(states[-1].thrust) > 0.5 * hover[:, 2].min(), START_TIMEOUT
        ), sim.output()
        # the same thrust stamped at the end of int32 time: refused, so the held command ages out
        commands.publish(command_msg(hover, "plus", Time(sec=LATEST_STAMP_SEC, nanosec=0)))
        assert sim.wait_for_output("rejected /module_commands: stamp", START_TIMEOUT), sim.output()
        assert "future_stamp_tolerance" in sim.output()
        assert ros.spin_until(
            lambda: max(states[-1].thrust) < 1e-3 * hover[:, 2].min(), START_TIMEOUT
        ), f"thrust still {max(states[-1].thrust)} N: the command was held past command_timeout"
        decayed = states[-1].header.stamp
        assert (
            decayed.sec < LATEST_STAMP_SEC
            and decayed.sec + decayed.nanosec * 1e-9 > COMMAND_TIMEOUT
        )
    finally:
        ros.node.destroy_publisher(structure_pub)
        ros.node.destroy_publisher(commands)
        ros.node.destroy_subscription(sub)
    assert sim.stop() == 0, sim.output()


def test_the_controller_refuses_an_odom_stamped_in_the_future(
    ros, start_executable, tmp_path, plus
):
    args = [
        "--ros-args",
        "--params-file",
        str(share_file("modquad_bringup", "config/control.yaml")),
        "--params-file",
        str(share_file("modquad_ctrl", "config/controller.yaml")),
    ]
    ctrl = start_executable("modquad_ctrl", "controller_node", *args)
    assert ctrl.wait_for_output("controller ready", START_TIMEOUT), ctrl.output()
    structure_pub = ros.node.create_publisher(FlightStructureMsg, "/flight_structure", LATCHED)
    odom_pub = ros.node.create_publisher(Odometry, "/odom", 10)
    answers: list[ModuleCommandArray] = []
    sub = ros.node.create_subscription(ModuleCommandArray, "/module_commands", answers.append, 50)
    try:
        structure_pub.publish(overflowing_mass(plus))
        assert ctrl.wait_for_output("rejected /flight_structure 'huge-mass'", START_TIMEOUT), (
            ctrl.output()
        )
        structure_pub.publish(structure_msg(plus, "plus"))
        assert ctrl.wait_for_output("controlling structure 'plus'", START_TIMEOUT), ctrl.output()
        assert ros.spin_until(lambda: odom_pub.get_subscription_count() >= 1, START_TIMEOUT)
        odom = Odometry(child_frame_id="structure")
        odom.header.frame_id = "world"
        odom.pose.pose.orientation.w = 1.0
        odom.header.stamp = Time(sec=LATEST_STAMP_SEC, nanosec=0)
        odom_pub.publish(odom)
        assert ctrl.wait_for_output("rejected /odom: stamp", START_TIMEOUT), ctrl.output()
        assert f"future_stamp_tolerance {DEFAULT_FUTURE_STAMP_TOLERANCE:g} s" in ctrl.output()
        odom.header.stamp = Time(sec=1, nanosec=0)  # sim time: long past on the node's wall clock
        odom_pub.publish(odom)
        assert ros.spin_until(lambda: bool(answers), START_TIMEOUT), ctrl.output()
        assert [a.header.stamp.sec for a in answers] == [1]
        assert ctrl.popen.poll() is None and "Traceback" not in ctrl.output()
    finally:
        ros.node.destroy_publisher(structure_pub)
        ros.node.destroy_publisher(odom_pub)
        ros.node.destroy_subscription(sub)
    assert ctrl.stop() == 0, ctrl.output()
