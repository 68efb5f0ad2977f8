"""simulator_node faults and disturbances over DDS: scripted faults, the ~/inject_fault service,
/module_states health and available max thrust, bad requests and bad parameters.

The installed executable runs as a subprocess in lockstep on the test run's ROS_DOMAIN_ID with
localhost-only discovery; every wait has a wall-clock deadline; the node is always stopped.
"""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.ros  # every test here talks DDS to installed nodes
rclpy = pytest.importorskip("rclpy")
pytest.importorskip("modquad_msgs.srv")

from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sim_helpers import (  # noqa: E402
    command_msg,
    spin_until,
    start_simulator,
    structure_msg,
)

from modquad_common.inventory import load_inventory  # noqa: E402
from modquad_common.structure import FlightStructure  # noqa: E402
from modquad_msgs.msg import FlightStructure as FlightStructureMsg  # noqa: E402
from modquad_msgs.msg import ModuleCommandArray, ModuleStateArray  # noqa: E402
from modquad_msgs.srv import InjectFault  # noqa: E402

PLUS = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
PERIOD_NS = 10_000_000  # control period of the shipped control.yaml (100 Hz)


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class HoverProbe:
    """Answers every /odom with the hover command of ``structure``; records /module_states."""

    def __init__(self, name: str, structure: FlightStructure, structure_id: str) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.structure_id = structure_id
        self.hover = np.zeros((structure.n, 3))
        self.hover[:, 2] = structure.masses * 9.81
        self.states: list[ModuleStateArray] = []
        self.odom_stamps: list[int] = []
        n = self.node
        self.structure_pub = n.create_publisher(FlightStructureMsg, "flight_structure", LATCHED)
        self.command_pub = n.create_publisher(ModuleCommandArray, "module_commands", 10)
        n.create_subscription(Odometry, "odom", self._on_odom, 50)
        n.create_subscription(ModuleStateArray, "module_states", self.states.append, 50)
        self.fault_client = n.create_client(InjectFault, "/simulator_node/inject_fault")
        self.structure_pub.publish(structure_msg(structure, structure_id))

    def _on_odom(self, msg: Odometry) -> None:
        self.odom_stamps.append(stamp_ns(msg.header.stamp))
        self.command_pub.publish(command_msg(self.hover, self.structure_id, msg.header.stamp))

    def spin_until(self, predicate, timeout: float) -> bool:
        return spin_until(self.executor, predicate, timeout)

    def inject(
        self, module_id: str, kind: str, factor: float = 0.0, at_time: float = -1.0
    ) -> InjectFault.Response:
        assert self.fault_client.wait_for_service(timeout_sec=15.0), (
            "inject_fault service not available"
        )
        request = InjectFault.Request(
            module_id=module_id, kind=kind, factor=factor, at_time=at_time
        )
        future = self.fault_client.call_async(request)
        assert self.spin_until(future.done, 10.0), "inject_fault did not answer"
        return future.result()

    def latest(self) -> ModuleStateArray:
        return max(self.states, key=lambda s: stamp_ns(s.header.stamp))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def test_scripted_and_injected_faults_show_in_module_states_and_bad_requests_are_refused(tmp_path):
    modules = load_inventory("five_equal")
    plus = FlightStructure(modules, PLUS, 0.4)
    ids = [m.id for m in plus.modules]
    max_thrust = plus.max_thrusts
    scripted = f"{ids[1]}:0.2:weak:0.5"
    sim = start_simulator(
        tmp_path,
        "faults",
        time_mode="lockstep",
        initial_position=[0.0, 0.0, 5.0],
        faults=[scripted],
        wind_force=[0.5, 0.0, 0.0],
        gust_force_std=[0.2, 0.2, 0.0],
        gust_seed=4,
    )
    probe = HoverProbe("sim_fault_probe", plus, "p")
    try:
        assert probe.spin_until(
            lambda: probe.states and stamp_ns(probe.latest().header.stamp) >= 300_000_000, 30.0
        ), sim.log()
        first = min(probe.states, key=lambda s: stamp_ns(s.header.stamp))
        assert list(first.health) == [ModuleStateArray.HEALTHY] * 5
        np.testing.assert_allclose(first.available_max_thrust, max_thrust)
        # the scripted weak fault strikes at 0.2 s after the flight start (the first /odom at 0)
        weak = [s for s in probe.states if s.health[1] == ModuleStateArray.WEAK]
        assert min(stamp_ns(s.header.stamp) for s in weak) == 200_000_000
        assert weak[-1].available_max_thrust[1] == pytest.approx(0.5 * max_thrust[1])

        # bad requests: success=false with the reason, nothing changes, the node keeps running
        refusals = {
            "unknown module": probe.inject("nobody", "dead"),
            "unknown kind": probe.inject(ids[2], "melted"),
            "factor": probe.inject(ids[2], "weak", factor=1.5),
            "past": probe.inject(ids[2], "dead", at_time=0.05),
            "nan": probe.inject(ids[2], "dead", at_time=float("nan")),
            "huge": probe.inject(ids[2], "dead", at_time=1e300),
        }
        assert {name: r.success for name, r in refusals.items()} == dict.fromkeys(refusals, False)
        assert "no module 'nobody'" in refusals["unknown module"].message
        assert "one of dead, weak, stuck" in refusals["unknown kind"].message
        assert "[0, 1)" in refusals["factor"].message
        assert "in the past" in refusals["past"].message
        assert "finite" in refusals["nan"].message
        assert "<= 1e+06 s" in refusals["huge"].message

        # a dead module now: /module_states says so at once (health DEAD, 0 N available, 0 N)
        answer = probe.inject(ids[2], "dead")
        assert answer.success and "struck at sim time" in answer.message, answer.message
        struck_ns = round(float(answer.message.split("sim time ")[1].split(" s")[0]) * 1e9)
        assert probe.spin_until(lambda: probe.latest().health[2] == ModuleStateArray.DEAD, 10.0), (
            sim.log()
        )
        dead = [s for s in probe.states if s.health[2] == ModuleStateArray.DEAD]
        # the state at the strike time was out already; the next one, a period later, shows it
        assert min(stamp_ns(s.header.stamp) for s in dead) == struck_ns + PERIOD_NS
        assert dead[0].available_max_thrust[2] == 0.0 and dead[0].thrust[2] == 0.0

        # a stuck fault scheduled 0.1 s ahead in sim time strikes then, holding its thrust
        at_time = (stamp_ns(probe.latest().header.stamp) + 100_000_000) * 1e-9
        assert probe.inject(ids[3], "stuck", at_time=at_time).success
        assert probe.spin_until(
            lambda: probe.latest().health[3] == ModuleStateArray.STUCK, 10.0
        ), sim.log()
        stuck = [s for s in probe.states if s.health[3] == ModuleStateArray.STUCK]
        assert min(stamp_ns(s.header.stamp) for s in stuck) == round(at_time * 1e9)
        assert stuck[-1].available_max_thrust[3] == pytest.approx(stuck[-1].thrust[3])
        assert list(probe.latest().health) == [0, 1, 3, 2, 0]

        count = len(probe.odom_stamps)
        assert probe.spin_until(lambda: len(probe.odom_stamps) > count + 10, 10.0), (
            "the node stopped stepping"
        )
    finally:
        probe.close()
        code = sim.stop()
    log = sim.log()
    assert code == 0, log
    assert log.count("module fault:") == 3, log  # each fault logged once
    assert log.count(f"module fault: {ids[2]} dead") == 1
    assert "fault rejected" in log


@pytest.mark.parametrize(
    ("overrides", "reason"),
    [
        ({"faults": ["m1:1.0:weak"]}, "needs a factor"),
        ({"faults": ["m1:soon:dead"]}, "must be numbers"),
        ({"faults": ["m1:1e300:dead"]}, "MAX_FAULT_TIME"),
        ({"gust_force_std": [1.0, -1.0, 0.0]}, "gust_force_std must be >= 0"),
        ({"wind_force": [1.0, 2.0]}, "wind_force must be 3 finite numbers"),
        (
            {"gust_force_std": [1.0, 0.0, 0.0], "gust_sample_period": 0.0015},
            "multiple of the physics step",
        ),
    ],
)
def test_invalid_fault_and_disturbance_parameters_stop_the_node_with_the_reason(
    tmp_path, overrides, reason
):
    sim = start_simulator(tmp_path, "bad_disturbance", **overrides)
    try:
        code = sim.process.wait(timeout=30)
    finally:
        sim.stop()
    assert code == 2 and reason in sim.log(), sim.log()


def fly_disturbed(tmp_path, name: str, gust_seed: int, steps: int = 60) -> np.ndarray:
    """Ground truth (steps + 1, 6) of a lockstep hover under wind, gusts, a payload step and a
    scripted fault, stamp-ordered.
    """
    plus = FlightStructure(load_inventory("five_equal"), PLUS, 0.4)
    sim = start_simulator(
        tmp_path,
        name,
        time_mode="lockstep",
        initial_position=[0.0, 0.0, 5.0],
        faults=["m2:0.25:stuck"],
        wind_force=[1.0, -0.5, 0.0],
        wind_torque=[0.0, 0.0, 0.05],
        gust_force_std=[1.0, 1.0, 0.5],
        gust_torque_std=[0.05, 0.05, 0.02],
        gust_time_constant=0.3,
        gust_seed=gust_seed,
        payload_mass=1.0,
        payload_inertia=[0.01, 0.01, 0.02],
        payload_time=0.3,
    )
    probe = HoverProbe(f"sim_{name}_probe", plus, "p")
    truth: dict[int, tuple[float, ...]] = {}

    def on_truth(odom):
        p, v = odom.pose.pose.position, odom.twist.twist.linear
        truth[stamp_ns(odom.header.stamp)] = (p.x, p.y, p.z, v.x, v.y, v.z)

    probe.node.create_subscription(Odometry, "ground_truth/odom", on_truth, 50)
    try:
        assert probe.spin_until(lambda: len(truth) > steps, 60.0), sim.log()
    finally:
        probe.close()
        code = sim.stop()
    assert code == 0, sim.log()
    keys = sorted(truth)[: steps + 1]
    assert np.all(np.diff(keys) == PERIOD_NS), "lockstep skipped or repeated a step"
    return np.array([truth[k] for k in keys])


def test_disturbed_lockstep_runs_are_bit_identical_for_a_gust_seed(tmp_path):
    first = fly_disturbed(tmp_path, "disturbed_a", gust_seed=11)
    again = fly_disturbed(tmp_path, "disturbed_b", gust_seed=11)
    other = fly_disturbed(tmp_path, "disturbed_c", gust_seed=12)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    # the wind (1, -0.5, 0) N pushes the hovering structure along +x, -y
    assert first[-1, 0] > 0.0 and first[-1, 1] < 0.0
