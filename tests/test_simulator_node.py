"""simulator_node over DDS: the installed executable as a subprocess, talked to with rclpy.

Runs on the ROS_DOMAIN_ID of the test run (ros2_ws/run_tests.sh sets one of its own) with
localhost-only discovery. Every wait has a wall-clock deadline; the node is always stopped.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

pytestmark = pytest.mark.ros  # every test here talks DDS to installed nodes
rclpy = pytest.importorskip("rclpy")
pytest.importorskip("modquad_msgs.msg")

from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sim_helpers import (  # noqa: E402
    command_msg,
    spin_until,
    start_simulator,
    structure_msg,
)
from std_srvs.srv import Trigger  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from modquad_common.inventory import load_inventory  # noqa: E402
from modquad_common.structure import FlightStructure  # noqa: E402
from modquad_msgs.msg import FlightStructure as FlightStructureMsg  # noqa: E402
from modquad_msgs.msg import ModuleCommandArray, ModuleStateArray  # noqa: E402

CONTROL_RATE = 100.0  # Hz, from the shipped control.yaml
PLUS = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])
TEE = np.array([[0, 0], [1, 0], [2, 0], [1, 1], [1, 2]])
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def hover(structure, scale=1.0, tilt=0.0):
    command = np.zeros((structure.n, 3))
    command[:, 2] = structure.masses * 9.81 * scale
    command[:, 0] = tilt
    return command


class Probe:
    """The test's side of the graph: publishes structures and commands, records what comes back."""

    def __init__(self, name: str) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.odom: list[tuple[float, Odometry]] = []
        self.truth: list[Odometry] = []
        self.states: list[ModuleStateArray] = []
        self.markers: list[MarkerArray] = []
        self.clock: list[Clock] = []
        self.answer = None  # callable(odom) -> ModuleCommandArray | None, called on every /odom
        n = self.node
        self.structure_pub = n.create_publisher(FlightStructureMsg, "flight_structure", LATCHED)
        self.command_pub = n.create_publisher(ModuleCommandArray, "module_commands", 10)
        n.create_subscription(Odometry, "odom", self._on_odom, 50)
        n.create_subscription(Odometry, "ground_truth/odom", self.truth.append, 50)
        n.create_subscription(ModuleStateArray, "module_states", self.states.append, 50)
        n.create_subscription(MarkerArray, "structure_markers", self.markers.append, 10)
        n.create_subscription(Clock, "clock", self.clock.append, 50)
        self.reset_client = n.create_client(Trigger, "reset")

    def _on_odom(self, msg: Odometry) -> None:
        self.odom.append((time.monotonic(), msg))
        if self.answer is not None:
            reply = self.answer(msg)
            if reply is not None:
                self.command_pub.publish(reply)

    def spin_until(self, predicate, timeout: float) -> bool:
        return spin_until(self.executor, predicate, timeout)

    def reset(self, timeout: float = 5.0) -> Trigger.Response:
        assert self.reset_client.wait_for_service(timeout_sec=timeout), (
            "reset service not available"
        )
        future = self.reset_client.call_async(Trigger.Request())
        assert self.spin_until(future.done, timeout), "reset service did not answer"
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def five():
    modules = load_inventory("five_equal")
    return FlightStructure(modules, PLUS, 0.4), FlightStructure(modules, TEE, 0.4)


def test_realtime_odom_at_control_rate_rejections_and_reset(tmp_path, five):
    plus, tee = five
    sim = start_simulator(tmp_path, "realtime", initial_position=[0.0, 0.0, 2.0])
    probe = Probe("sim_test_realtime")
    try:
        # A structure whose positions disagree with its AIM is rejected: nothing is flown.
        bad = structure_msg(plus, "bad")
        bad.positions[0].x += 0.3
        probe.structure_pub.publish(bad)
        assert probe.spin_until(lambda: "rejected /flight_structure 'bad'" in sim.log(), 20.0), (
            sim.log()
        )
        assert not probe.odom
        probe.structure_pub.publish(structure_msg(plus, "plus"))
        assert probe.spin_until(lambda: len(probe.odom) > 5, 10.0), sim.log()

        # Commands for another structure are rejected (warning), thrust stays at zero.
        probe.answer = lambda odom: command_msg(hover(plus), "other", odom.header.stamp)
        assert probe.spin_until(
            lambda: "rejected /module_commands: command for structure 'other'" in sim.log(), 5.0
        ), sim.log()
        assert all(max(s.thrust) == 0.0 for s in probe.states)

        # Hover commands answering each /odom: received at the control rate, thrust -> m g.
        probe.answer = lambda odom: command_msg(hover(plus, 1.2), "plus", odom.header.stamp)
        probe.odom.clear()
        assert probe.spin_until(lambda: len(probe.odom) >= 150, 10.0)
        wall = np.array([t for t, _ in probe.odom])
        stamps = np.array([stamp_ns(m.header.stamp) for _, m in probe.odom])
        assert np.all(
            np.diff(stamps) == round(1e9 / CONTROL_RATE)
        )  # one message per control period
        achieved = (len(wall) - 1) / (wall[-1] - wall[0])
        assert achieved > 0.5 * CONTROL_RATE, (
            f"/odom at {achieved:.1f} Hz, requested {CONTROL_RATE} Hz"
        )
        np.testing.assert_allclose(probe.states[-1].thrust, hover(plus, 1.2)[:, 2], rtol=1e-3)
        assert probe.states[-1].structure_id == "plus"
        assert (
            probe.odom[-1][1].header.frame_id == "world"
            and probe.odom[-1][1].child_frame_id == "structure"
        )
        assert probe.truth[-1].twist.twist.linear.z > 0.5  # 1.2 x hover climbs
        assert (
            min(m.pose.pose.position.z for m in probe.truth) > 0.0
        )  # started at 2 m, never landed
        assert set(stamps[:-5].tolist()) <= {
            stamp_ns(c.clock) for c in probe.clock
        }  # /clock = sim time
        arrows = [m for m in probe.markers[-1].markers]
        assert len(arrows) == plus.n and {m.ns for m in arrows} == {"thrust"}
        assert {m.header.frame_id for m in arrows} == {"world"}

        # A new structure in flight waits for reset; reset flies it from the initial pose at rest.
        probe.structure_pub.publish(structure_msg(tee, "tee"))
        assert probe.spin_until(lambda: "takes effect on reset" in sim.log(), 5.0), sim.log()
        assert probe.states[-1].structure_id == "plus"
        probe.answer = None
        count = len(probe.truth)
        response = probe.reset()
        assert response.success and "tee" in response.message
        assert probe.spin_until(lambda: any(s.structure_id == "tee" for s in probe.states), 5.0)
        reset_stamp = next(
            stamp_ns(s.header.stamp) for s in probe.states if s.structure_id == "tee"
        )
        assert probe.spin_until(
            lambda: any(stamp_ns(m.header.stamp) == reset_stamp for m in probe.truth[count:]), 5.0
        )
        first = next(m for m in probe.truth[count:] if stamp_ns(m.header.stamp) == reset_stamp)
        position, velocity = first.pose.pose.position, first.twist.twist.linear
        assert (position.x, position.y, position.z) == (0.0, 0.0, 2.0)
        assert (velocity.x, velocity.y, velocity.z) == (0.0, 0.0, 0.0)
        assert len({stamp_ns(m.header.stamp) for m in probe.truth}) == len(
            probe.truth
        )  # stamps unique
    finally:
        probe.close()
        code = sim.stop()
    assert code == 0, sim.log()


def fly_lockstep(tmp_path, name: str, structure, steps: int, seed: int):
    """Drive a lockstep simulator for ``steps`` control periods; returns the (stamp-ordered)
    measured and true states and the wall time the steps took.
    """
    sim = start_simulator(
        tmp_path, name, time_mode="lockstep", seed=seed, initial_position=[0.0, 0.0, 1.0]
    )
    probe = Probe(f"sim_test_{name}")
    measured, truth = {}, {}

    def answer(odom):
        stamp = stamp_ns(odom.header.stamp)
        if stamp in measured:
            return None  # a re-send of a state already answered
        p, q, v, w = (
            odom.pose.pose.position,
            odom.pose.pose.orientation,
            odom.twist.twist.linear,
            odom.twist.twist.angular,
        )
        measured[stamp] = (p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z, w.x, w.y, w.z)
        # a reproducible, state-dependent command: climb and tilt depending on the measured height
        tilt = 0.05 * np.tanh(p.z - 1.0)
        command = hover(structure, 1.3, tilt)
        if len(measured) == 50:
            command[2, 1] = np.nan  # rejected: the last valid command is held and the run goes on
        return command_msg(command, "s", odom.header.stamp)

    def on_truth(odom):
        p, v = odom.pose.pose.position, odom.twist.twist.linear
        truth[stamp_ns(odom.header.stamp)] = (p.x, p.y, p.z, v.x, v.y, v.z)

    probe.node.create_subscription(Odometry, "ground_truth/odom", on_truth, 50)
    try:
        probe.answer = answer
        probe.structure_pub.publish(structure_msg(structure, "s"))
        assert probe.spin_until(lambda: len(measured) >= 1, 20.0), sim.log()
        start = time.monotonic()
        assert probe.spin_until(lambda: len(measured) >= steps + 1, 60.0), sim.log()
        wall = time.monotonic() - start
        keys = sorted(measured)[: steps + 1]
        assert probe.spin_until(lambda: all(k in truth for k in keys), 5.0), "ground truth missing"
    finally:
        probe.close()
        code = sim.stop()
    assert code == 0, sim.log()
    assert "rejected /module_commands (holding the last valid command)" in sim.log()
    assert np.all(np.diff(keys) == round(1e9 / CONTROL_RATE)), (
        "lockstep skipped or repeated a step"
    )
    return np.array([measured[k] for k in keys]), np.array([truth[k] for k in keys]), wall


def test_lockstep_is_bit_identical_for_one_seed(tmp_path, five):
    plus, _ = five
    steps = 150
    measured_a, truth_a, wall_a = fly_lockstep(tmp_path, "lockstep_a", plus, steps, seed=3)
    measured_b, truth_b, wall_b = fly_lockstep(tmp_path, "lockstep_b", plus, steps, seed=3)
    assert measured_a.shape == (steps + 1, 13) and truth_a.shape == (steps + 1, 6)
    np.testing.assert_array_equal(measured_a, measured_b)
    np.testing.assert_array_equal(truth_a, truth_b)
    assert (
        truth_a[-1, 5] > 0.5 and truth_a[-1, 0] != 0.0
    )  # it really flew: climbing (1.3 x hover), tilted
    assert np.any(measured_a[1:, 0:3] != truth_a[1:, 0:3])  # /odom carries noise
    print(
        f"lockstep: {steps} steps of {1 / CONTROL_RATE:g} s "
        f"in {wall_a:.2f} s / {wall_b:.2f} s wall"
    )


def test_conversions_quaternion_order_twist_frame_and_structure_round_trip(five):
    from modquad_common.body_state import make_state
    from modquad_common.ros.messages import time_msg
    from modquad_common.ros.structure_msgs import structure_from_msg, StructureMessageError
    from modquad_sim.conversions import (
        command_from_msg,
        CommandMismatchError,
        odometry_msg,
        transform_msg,
    )

    yaw = np.pi / 2  # structure x axis = world y axis
    state = make_state(
        (1.0, 2.0, 3.0),
        (0.0, 1.0, 0.0),
        (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)),
        (0.1, 0.2, 0.3),
    )
    odom = odometry_msg(state, 1_500_000_000, "world", "structure")
    q = odom.pose.pose.orientation
    np.testing.assert_allclose([q.x, q.y, q.z, q.w], [0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])
    v = odom.twist.twist.linear
    np.testing.assert_allclose(
        [v.x, v.y, v.z], [1.0, 0.0, 0.0], atol=1e-15
    )  # world +y = structure +x
    assert (odom.header.stamp.sec, odom.header.stamp.nanosec) == (1, 500_000_000)
    tf = transform_msg(state, 7, "world", "structure")
    assert (tf.transform.rotation.w, tf.transform.translation.z) == (q.w, 3.0)

    plus, tee = five
    assert structure_from_msg(structure_msg(plus, "p")).aim.tolist() == plus.aim.tolist()
    bad = structure_msg(plus, "p")
    bad.aim = bad.aim[:-4]
    with pytest.raises(
        StructureMessageError, match="the AIM has 16 entries; 5 modules need 4 n = 20"
    ):
        structure_from_msg(bad)
    command = np.arange(15, dtype=float).reshape(5, 3)
    parsed, stamp = command_from_msg(command_msg(command, "p", time_msg(42)), "p", 5)
    np.testing.assert_array_equal(parsed, command)
    assert stamp == 42
    with pytest.raises(CommandMismatchError, match="structure 'q'"):
        command_from_msg(command_msg(command, "q", time_msg(0)), "p", 5)
    with pytest.raises(CommandMismatchError, match="lengths"):
        command_from_msg(command_msg(command[:4], "p", time_msg(0)), "p", 5)


def test_invalid_parameters_stop_the_node_with_a_clear_message(tmp_path):
    sim = start_simulator(tmp_path, "bad_mode", time_mode="warp")
    try:
        code = sim.process.wait(timeout=30)
    finally:
        sim.stop()
    assert code == 2 and "time_mode must be one of realtime, lockstep" in sim.log(), sim.log()
    sim = start_simulator(tmp_path, "bad_rate", physics_rate=250.0)
    try:
        code = sim.process.wait(timeout=30)
    finally:
        sim.stop()
    assert code == 2 and "integer multiple of control_rate" in sim.log(), sim.log()


def test_runtime_parameter_changes_get_the_start_up_checks(tmp_path):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    sim = start_simulator(tmp_path, "params")
    probe = Probe("sim_params_probe")
    try:
        client = probe.node.create_client(SetParameters, "/simulator_node/set_parameters")
        assert client.wait_for_service(timeout_sec=15.0), sim.log()

        def set_timeout(seconds):
            value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=seconds)
            future = client.call_async(
                SetParameters.Request(parameters=[Parameter(name="command_timeout", value=value)])
            )
            assert probe.spin_until(future.done, 10.0)
            return future.result().results[0]

        refused = set_timeout(0.005)  # below the 10 ms control period: refused, as at start-up
        assert not refused.successful and "control period" in refused.reason
        assert set_timeout(0.2).successful
    finally:
        probe.close()
        sim.stop()
