"""controller_node + simulator_node over DDS: the installed executables in lockstep.

The test publishes a /flight_structure (transient local) and listens; the controller answers
every /odom of the simulator, so the structure takes off from the ground and hovers / tracks its
reference in sim time. Every wait has a wall-clock deadline; the processes are always stopped
(conftest.start_executable).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

pytestmark = pytest.mark.ros  # every test here talks DDS to installed nodes
rclpy = pytest.importorskip("rclpy")
pytest.importorskip("modquad_msgs.msg")

from geometry_msgs.msg import Transform, WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sim_helpers import share_file, structure_msg  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint  # noqa: E402

from modquad_common.inventory import load_inventory  # noqa: E402
from modquad_common.structure import FlightStructure  # noqa: E402
from modquad_msgs.msg import FlightStructure as FlightStructureMsg  # noqa: E402
from modquad_msgs.msg import ModuleCommandArray  # noqa: E402
from modquad_sim.metrics import tracking_metrics  # noqa: E402

PLUS = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
NS = 1_000_000_000
START_TIMEOUT = 15.0  # s wall for the nodes to come up and the first answers to flow


def ns(stamp) -> int:
    return stamp.sec * NS + stamp.nanosec


class Listener:
    """Records what the pair publishes (on the shared test node)."""

    def __init__(self, ros, suffix: str) -> None:
        node = ros.node
        self.truth: list[Odometry] = []
        self.odom_stamps: list[int] = []
        self.commands: list[ModuleCommandArray] = []
        self.references: list[MultiDOFJointTrajectory] = []
        self.wrenches: list[WrenchStamped] = []
        self.subscriptions = [
            node.create_subscription(Odometry, "ground_truth/odom", self.truth.append, 500),
            node.create_subscription(
                Odometry, "odom", lambda m: self.odom_stamps.append(ns(m.header.stamp)), 500
            ),
            node.create_subscription(
                ModuleCommandArray, "module_commands", self.commands.append, 500
            ),
            node.create_subscription(
                MultiDOFJointTrajectory, "reference", self.references.append, 500
            ),
            node.create_subscription(WrenchStamped, "wrench_cmd", self.wrenches.append, 500),
        ]
        self.structure_pub = node.create_publisher(FlightStructureMsg, "flight_structure", LATCHED)
        self.reference_pub = node.create_publisher(MultiDOFJointTrajectory, "reference", 10)
        self.odom_pub = node.create_publisher(Odometry, "odom", 10)
        self.node = node
        self.suffix = suffix

    def sim_time(self) -> float:
        return ns(self.truth[-1].header.stamp) / NS if self.truth else 0.0

    def close(self) -> None:
        for sub in self.subscriptions:
            self.node.destroy_subscription(sub)
        for pub in (self.structure_pub, self.reference_pub, self.odom_pub):
            self.node.destroy_publisher(pub)

    def truth_arrays(self, since: float):
        rows = [m for m in self.truth if ns(m.header.stamp) >= since * NS]
        stamps = np.array([ns(m.header.stamp) for m in rows], dtype=np.int64)
        p = np.array(
            [
                [m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                for m in rows
            ]
        )
        q = np.array(
            [
                [
                    m.pose.pose.orientation.x,
                    m.pose.pose.orientation.y,
                    m.pose.pose.orientation.z,
                    m.pose.pose.orientation.w,
                ]
                for m in rows
            ]
        )
        return stamps, p, q


def _params(tmp_path, name: str, node: str, values: dict) -> str:
    path = tmp_path / name
    path.write_text(yaml.safe_dump({node: {"ros__parameters": values}}))
    return str(path)


def _start_pair(start_executable, tmp_path, controller_values: dict):
    control = str(share_file("modquad_bringup", "config/control.yaml"))
    sim_args = [
        "--ros-args",
        "--params-file",
        control,
        "--params-file",
        str(share_file("modquad_sim", "config/simulator.yaml")),
        "--params-file",
        _params(
            tmp_path,
            "sim.yaml",
            "simulator_node",
            {"time_mode": "lockstep", "marker_rate": 0.0, "seed": 3},
        ),
    ]
    ctrl_args = [
        "--ros-args",
        "--params-file",
        control,
        "--params-file",
        str(share_file("modquad_ctrl", "config/controller.yaml")),
        "--params-file",
        _params(tmp_path, "ctrl.yaml", "controller_node", controller_values),
    ]
    sim = start_executable("modquad_sim", "simulator_node", *sim_args)
    ctrl = start_executable("modquad_ctrl", "controller_node", *ctrl_args)
    for process, text in ((sim, "simulator ready"), (ctrl, "controller ready")):
        assert process.wait_for_output(text, START_TIMEOUT), process.output()
    return sim, ctrl


@pytest.fixture(scope="module")
def plus():
    return FlightStructure(load_inventory("five_equal"), PLUS, 0.4)


def _fly(ros, listener, structure, structure_id: str, sim_seconds: float, processes) -> None:
    listener.structure_pub.publish(structure_msg(structure, structure_id))
    reached = ros.spin_until(lambda: listener.sim_time() >= sim_seconds, timeout=25.0)
    logs = "\n".join(p.output()[-2000:] for p in processes)
    assert reached, f"sim time reached only {listener.sim_time():.2f} s\n{logs}"


@pytest.mark.slow
def test_takes_off_and_hovers_in_lockstep(ros, start_executable, tmp_path, plus):
    listener = Listener(ros, "hover")
    try:
        sim, ctrl = _start_pair(start_executable, tmp_path, {"trajectory": "hover", "height": 1.0})
        _fly(ros, listener, plus, "plus-hover", 6.0, (sim, ctrl))
        stamps, p, _ = listener.truth_arrays(since=4.0)
        assert stamps.size > 50
        # took off from the ground (z = 0) and holds [0, 0, 1] within the noise (std 5 mm)
        assert np.abs(p - [0.0, 0.0, 1.0]).max() < 0.03
        # lockstep: every command answers an /odom stamp, for the current structure
        assert {c.structure_id for c in listener.commands} == {"plus-hover"}
        command_stamps = {ns(c.header.stamp) for c in listener.commands}

        # /odom and /module_commands are separate streams (no order between them): wait until
        # the /odom of every answer seen so far has arrived too
        def answered() -> bool:
            return command_stamps <= set(listener.odom_stamps)

        assert ros.spin_until(answered, timeout=10.0), command_stamps - set(listener.odom_stamps)
        assert len(command_stamps) > 400
        last = listener.commands[-1]
        assert len(last.thrust) == plus.n
        assert sum(last.thrust) == pytest.approx(plus.total_mass * 9.81, rel=0.1)
        # the setpoint it tracks is published with the answer's stamp
        ref = listener.references[-1]
        assert ref.joint_names == ["structure"]
        np.testing.assert_allclose(
            [
                ref.points[0].transforms[0].translation.x,
                ref.points[0].transforms[0].translation.y,
                ref.points[0].transforms[0].translation.z,
            ],
            [0.0, 0.0, 1.0],
        )
        assert listener.wrenches[-1].header.frame_id == "structure"
        assert listener.wrenches[-1].wrench.force.z == pytest.approx(
            plus.total_mass * 9.81, rel=0.1
        )
        # a bad /odom (NaN) gets a warning and the hover failsafe, not a crash; the flight goes on
        bad = Odometry()
        bad.header.stamp.sec = 999
        bad.pose.pose.position.x = math.nan
        bad.pose.pose.orientation.w = 1.0
        listener.odom_pub.publish(bad)
        now = listener.sim_time()
        assert ros.spin_until(lambda: listener.sim_time() >= now + 0.5, timeout=10.0)
        assert ctrl.wait_for_output("bad /odom", 5.0)
        assert ctrl.wait_for_output("good /odom again after the failsafe", 5.0)
        assert ctrl.popen.poll() is None
        # Ctrl-C: a clean exit while the lockstep loop is busy
        assert ctrl.stop() == 0, ctrl.output()[-2000:]
        assert "Traceback" not in ctrl.output()
    finally:
        listener.close()


@pytest.mark.slow
def test_tracks_an_external_reference(ros, start_executable, tmp_path, plus):
    listener = Listener(ros, "external")
    try:
        sim, ctrl = _start_pair(start_executable, tmp_path, {"trajectory": "external"})
        target = (0.5, -0.3, 0.8)
        msg = MultiDOFJointTrajectory(joint_names=["structure"])
        msg.header.frame_id = "world"
        transform = Transform()
        transform.translation.x, transform.translation.y, transform.translation.z = target
        transform.rotation.w = 1.0
        msg.points = [MultiDOFJointTrajectoryPoint(transforms=[transform])]
        # a volatile topic: keep publishing (20 Hz wall) so the controller gets it once matched
        timer = ros.node.create_timer(0.05, lambda: listener.reference_pub.publish(msg))
        try:
            _fly(ros, listener, plus, "plus-external", 6.0, (sim, ctrl))
        finally:
            ros.node.destroy_timer(timer)
        stamps, p, _ = listener.truth_arrays(since=5.0)
        assert stamps.size > 30
        assert np.abs(p - target).max() < 0.03, p[-1]
        assert {c.structure_id for c in listener.commands} == {"plus-external"}
    finally:
        listener.close()


@pytest.mark.slow
def test_tracks_the_circle(ros, start_executable, tmp_path, plus):
    listener = Listener(ros, "circle")
    try:
        sim, ctrl = _start_pair(
            start_executable, tmp_path, {"trajectory": "circle", "height": 1.0}
        )
        _fly(ros, listener, plus, "plus-circle", 9.0, (sim, ctrl))
        stamps, p, q = listener.truth_arrays(since=5.0)
        refs = [r for r in listener.references if ns(r.header.stamp) >= 5 * NS]
        ref_stamps = np.array([ns(r.header.stamp) for r in refs], dtype=np.int64)
        order = np.argsort(ref_stamps, kind="stable")
        t = [refs[i].points[0].transforms[0] for i in order]
        ref_p = np.array([[x.translation.x, x.translation.y, x.translation.z] for x in t])
        ref_q = np.array([[x.rotation.x, x.rotation.y, x.rotation.z, x.rotation.w] for x in t])
        metrics = tracking_metrics(stamps, p, q, ref_stamps[order], ref_p, ref_q)
        # the circle moves at 0.63 m/s; noise std 5 mm: the ROS-free runner gets 6 mm RMS
        assert metrics.position_rms < 0.03, metrics
        assert metrics.attitude_rms < 0.02, metrics
        radius = np.hypot(p[:, 0], p[:, 1])
        assert np.abs(radius - 1.0).max() < 0.05
    finally:
        listener.close()


def test_bad_parameters_exit_with_a_reason(start_executable, tmp_path):
    values = {"trajectory": "loop"}
    ctrl = start_executable(
        "modquad_ctrl",
        "controller_node",
        "--ros-args",
        "--params-file",
        _params(tmp_path, "bad.yaml", "controller_node", values),
    )
    ctrl.popen.wait(timeout=15.0)
    assert ctrl.popen.returncode == 2
    assert "trajectory must be one of" in ctrl.output()
    gains = {"integral_ratio": 3.0, "position_damping": 1.0}
    ctrl = start_executable(
        "modquad_ctrl",
        "controller_node",
        "--ros-args",
        "--params-file",
        _params(tmp_path, "bad2.yaml", "controller_node", gains),
    )
    ctrl.popen.wait(timeout=15.0)
    assert ctrl.popen.returncode == 2
    assert "integral_ratio" in ctrl.output()
    bad_values = (
        ("gain_mode", "adaptive"),
        ("allocation", "pinv"),
        ("allocation_priority", "level_first"),
        ("feedforward_model", "exact"),
    )
    for name, value in bad_values:
        ctrl = start_executable(
            "modquad_ctrl",
            "controller_node",
            "--ros-args",
            "--params-file",
            _params(tmp_path, f"bad_{name}.yaml", "controller_node", {name: value}),
        )
        ctrl.popen.wait(timeout=15.0)
        assert ctrl.popen.returncode == 2
        assert f"{name} must be one of" in ctrl.output()


def test_a_new_structure_in_flight_waits_for_the_simulator_reset(
    ros, start_executable, tmp_path, plus
):
    """Re-planning in flight: the simulator keeps flying the old layout until `reset`, and so
    must the controller, or every command would be rejected as a mismatch.
    """
    from std_srvs.srv import Trigger

    listener = Listener(ros, "replan")
    try:
        sim, ctrl = _start_pair(start_executable, tmp_path, {"trajectory": "hover", "height": 1.0})
        _fly(ros, listener, plus, "plus-a", 2.0, (sim, ctrl))
        tee = FlightStructure(
            load_inventory("five_equal"), np.array([[0, 0], [1, 0], [2, 0], [1, 1], [1, 2]]), 0.4
        )
        listener.structure_pub.publish(structure_msg(tee, "tee-b"))
        now = listener.sim_time()
        assert ros.spin_until(lambda: listener.sim_time() >= now + 1.0, timeout=15.0), (
            ctrl.output()[-2000:]
        )
        assert ctrl.wait_for_output("pending", 5.0)
        assert listener.commands[-1].structure_id == "plus-a"  # still flying the old layout
        assert "rejected /module_commands" not in sim.output()  # ... and the simulator accepts it
        reset = ros.node.create_client(Trigger, "reset")
        try:
            assert reset.wait_for_service(timeout_sec=10.0)
            assert ros.call(reset, Trigger.Request(), 10.0).success
        finally:
            ros.node.destroy_client(reset)
        now = listener.sim_time()
        assert ros.spin_until(lambda: listener.sim_time() >= now + 2.0, timeout=15.0), (
            sim.output()[-2000:]
        )
        assert listener.commands[-1].structure_id == "tee-b"
        # (an answer already on its way at the reset may be refused once; the flight goes on)
        assert ctrl.wait_for_output("the simulator took it", 5.0)
    finally:
        listener.close()


def test_a_fault_injected_in_flight_is_allocated_around_within_one_period(
    ros, start_executable, tmp_path, plus
):
    """simulator_node + controller_node in lockstep; module 2 of the plus dies through the
    simulator's ~/inject_fault mid-flight: from the first /module_states that shows it, the
    controller's commands drop the module within one control period (the stated latency), the
    status says so, and the structure keeps hovering.
    """
    from std_msgs.msg import String

    from modquad_msgs.msg import ModuleStateArray
    from modquad_msgs.srv import InjectFault

    listener = Listener(ros, "fault")
    states: list[ModuleStateArray] = []
    statuses: list[str] = []
    node = ros.node
    state_sub = node.create_subscription(ModuleStateArray, "module_states", states.append, 500)
    status_sub = node.create_subscription(
        String, "controller_node/status", lambda m: statuses.append(m.data), LATCHED
    )
    client = node.create_client(InjectFault, "simulator_node/inject_fault")
    dead = 1  # cell (1, 0)
    period = NS // 100
    try:
        sim, ctrl = _start_pair(start_executable, tmp_path, {"trajectory": "hover", "height": 1.0})
        _fly(ros, listener, plus, "plus-fault", 3.0, (sim, ctrl))
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(
            InjectFault.Request(
                module_id=plus.modules[dead].id, kind="dead", factor=0.0, at_time=-1.0
            )
        )
        assert ros.spin_until(future.done, 10.0)
        assert future.result().success, future.result().message
        now = listener.sim_time()
        assert ros.spin_until(lambda: listener.sim_time() >= now + 2.0, timeout=25.0)

        def dead_stamps() -> list[int]:
            return [
                ns(m.header.stamp)
                for m in states
                if m.structure_id == "plus-fault" and m.health[dead] == ModuleStateArray.DEAD
            ]

        # /module_states and /odom reach this node through different subscriptions: on a loaded
        # machine the states may still be queued when /odom says 2 s have passed
        assert ros.spin_until(lambda: bool(dead_stamps()), timeout=25.0), (
            "no /module_states showed the fault"
        )
        first_dead = min(dead_stamps())
        # likewise the commands answering the states after it
        assert ros.spin_until(
            lambda: any(ns(c.header.stamp) >= first_dead + period for c in listener.commands),
            timeout=25.0,
        ), "no command answered a /module_states after the fault"
        commands = sorted(
            ((ns(c.header.stamp), c.thrust[dead]) for c in listener.commands), key=lambda x: x[0]
        )
        assert all(
            thrust > 0.0 for stamp, thrust in commands if stamp < first_dead
        )  # before the fault
        late = [thrust for stamp, thrust in commands if stamp >= first_dead + period]
        assert late and all(thrust == 0.0 for thrust in late)  # latency <= 1 control period
        assert ros.spin_until(lambda: any("dead" in s for s in statuses), timeout=5.0)
        assert any(s.startswith("ok; module") and "dead" in s for s in statuses), statuses
        assert ctrl.wait_for_output("module health of 'plus-fault'", 5.0)
        _, p, _ = listener.truth_arrays(since=now + 1.0)
        assert np.abs(p - [0.0, 0.0, 1.0]).max() < 0.05
    finally:
        node.destroy_subscription(state_sub)
        node.destroy_subscription(status_sub)
        node.destroy_client(client)
        listener.close()


def test_stale_odometry_gets_the_open_loop_descent_and_recovers(
    ros, start_executable, tmp_path, plus
):
    """controller_node alone (no simulator): the test is its /odom source. While /odom flows the
    controller answers each one; when it stops for odom_timeout of the node's (wall) clock, the
    controller flies the open-loop descent on its own timer (issue 15: it used to command the
    hover wrench, which held a blind structure up; the assertion on the hover thrust is replaced
    by the descent's) and says so on ~/status with one text while it lasts; the next /odom ends
    the failsafe.
    """
    from std_msgs.msg import String

    listener = Listener(ros, "stale")
    statuses: list[str] = []
    status_sub = ros.node.create_subscription(
        String, "controller_node/status", lambda m: statuses.append(m.data), LATCHED
    )
    control = str(share_file("modquad_bringup", "config/control.yaml"))
    values = {"trajectory": "hover", "height": 1.0, "odom_timeout": 0.3}
    ctrl = start_executable(
        "modquad_ctrl",
        "controller_node",
        "--ros-args",
        "--params-file",
        control,
        "--params-file",
        _params(tmp_path, "ctrl.yaml", "controller_node", values),
    )
    try:
        assert ctrl.wait_for_output("controller ready", START_TIMEOUT), ctrl.output()
        listener.structure_pub.publish(structure_msg(plus, "plus-stale"))
        assert ctrl.wait_for_output("controlling structure 'plus-stale'", START_TIMEOUT)

        def send_odom(k: int) -> None:
            odom = Odometry()
            odom.header.stamp.sec, odom.header.stamp.nanosec = divmod(k * 10_000_000, NS)
            odom.pose.pose.position.z = 1.0
            odom.pose.pose.orientation.w = 1.0
            listener.odom_pub.publish(odom)

        for k in range(1, 6):
            send_odom(k)
            assert ros.spin_until(lambda k=k: len(listener.commands) >= k, timeout=10.0)
        answered = {ns(c.header.stamp) for c in listener.commands}
        assert answered == {k * 10_000_000 for k in range(1, 6)}
        # silence: failsafe commands stamped with the node's clock, a descent: less than the
        # weight while the descent speeds up (by the landing acceleration, 1 m/s^2)
        assert ros.spin_until(lambda: any("failsafe: no /odom" in s for s in statuses), 10.0)
        assert ros.spin_until(lambda: len(listener.commands) >= 8, timeout=10.0)
        failsafe = listener.commands[-1]
        assert ns(failsafe.header.stamp) not in answered
        weight = plus.total_mass * 9.81
        assert weight - plus.total_mass * 1.0 - 1e-6 <= sum(failsafe.thrust) < weight
        # one status text for the whole failsafe: no counter in it
        assert len({s for s in statuses if "failsafe" in s}) == 1, statuses
        send_odom(6)
        assert ros.spin_until(lambda: statuses and "failsafe" not in statuses[-1], timeout=10.0)
        assert ctrl.wait_for_output("good /odom again after the failsafe", 5.0)
        assert ctrl.popen.poll() is None
    finally:
        ros.node.destroy_subscription(status_sub)
        listener.close()
