"""controller_node flight supervision over DDS (issue 15; issue 16 item 8): the installed nodes.

* ``takeoff`` / ``land`` services and the phases on /diagnostics, landing speeds;
* /odom and /module_states paired by stamp, whatever order they arrive in;
* a /module_states the controller rejects never switches the structure (issue 16 item 8);
* two lockstep runs bit-identical at a fault instant;
* faults at take-off and mid-manoeuvre on the aggressive reference: no command above the
  availability it answers;
* /odom cut in ``time_mode: realtime``: the open-loop descent, accepted by the simulator.

Every wait has a wall-clock deadline; the processes are always stopped
(conftest.start_executable).
"""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.ros  # every test here talks DDS to installed nodes
rclpy = pytest.importorskip("rclpy")
pytest.importorskip("modquad_msgs.msg")

from flight_graph import AGGRESSIVE, NS, Recorder, stamp_of, start_graph  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from modquad_common.inventory import load_inventory  # noqa: E402
from modquad_common.structure import FlightStructure  # noqa: E402
from modquad_msgs.msg import ModuleStateArray  # noqa: E402

PLUS = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])
PERIOD_NS = NS // 100
LOCKSTEP = {"time_mode": "lockstep", "marker_rate": 0.0, "seed": 3}


@pytest.fixture(scope="module")
def plus():
    return FlightStructure(load_inventory("five_equal"), PLUS, 0.4)


def _call(ros, name: str) -> Trigger.Response:
    client = ros.node.create_client(Trigger, name)
    try:
        return ros.call(client, Trigger.Request(), 10.0)
    finally:
        ros.node.destroy_client(client)


def _wait_sim(ros, recorder: Recorder, seconds: float, processes, timeout: float = 60.0) -> None:
    reached = ros.spin_until(lambda: recorder.sim_time() >= seconds, timeout=timeout)
    logs = "\n".join(p.output()[-2000:] for p in processes)
    assert reached, f"sim time reached only {recorder.sim_time():.2f} s\n{logs}"


def test_takeoff_and_land_services_phases_and_landing_speeds(
    ros, start_executable, tmp_path, plus
):
    recorder = Recorder(ros)
    try:
        processes = start_graph(
            start_executable,
            tmp_path,
            {"trajectory": "hover", "auto_takeoff": False, "use_sim_time": True},
            LOCKSTEP,
        )
        recorder.publish_structure(plus, "plus-phases")
        _wait_sim(ros, recorder, 1.0, processes)
        # no take-off requested: on the ground, idle
        assert set(recorder.phases()) == {"on_ground"}
        assert all(sum(c.thrust) == 0.0 for c in recorder.commands)
        assert not _call(ros, "land").success  # not airborne
        response = _call(ros, "takeoff")
        assert response.success, response.message
        start = recorder.sim_time()
        _wait_sim(ros, recorder, start + 5.0, processes)
        t, data = recorder.truth_arrays()
        assert abs(data[-1, 2] - 1.0) < 0.05  # took off and holds 1 m
        assert not _call(ros, "takeoff").success  # already airborne
        response = _call(ros, "land")
        assert response.success, response.message
        landing = recorder.sim_time()
        assert ros.spin_until(lambda: "landed" in recorder.phases(), timeout=60.0), (
            recorder.phases()[-5:]
        )
        phases = [p for k, p in enumerate(recorder.phases()) if k == 0 or p != "on_ground"]
        order = list(dict.fromkeys(phases))
        assert order == ["on_ground", "takeoff", "flight", "landing", "landed"], order
        t, data = recorder.truth_arrays()
        descent = data[t >= landing]
        assert -descent[:, 5].min() <= 0.5  # descends at <= 0.5 m/s
        contact = int(np.argmax(descent[:, 2] <= 1e-3))
        assert contact > 0
        assert max(-descent[contact - 1, 5], -descent[contact, 5]) <= 0.3  # touches down gently
        assert any("landed" in s for s in recorder.statuses)
        # /diagnostics on state changes and a heartbeat per sim second, not every period
        assert len(recorder.diagnostics) < 3 * recorder.sim_time() + 20
    finally:
        recorder.close()


def _states_msg(structure_id: str, stamp_ns: int, n: int, dead: int | None = None):
    msg = ModuleStateArray(structure_id=structure_id)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, NS)
    msg.tilt, msg.twist, msg.thrust = [0.0] * n, [0.0] * n, [20.0] * n
    msg.available_max_thrust = [60.0] * n
    msg.health = [ModuleStateArray.HEALTHY] * n
    if dead is not None:
        msg.available_max_thrust[dead], msg.health[dead] = 0.0, ModuleStateArray.DEAD
    return msg


def _odom_msg(stamp_ns: int, z: float = 1.0) -> Odometry:
    odom = Odometry()
    odom.header.stamp.sec, odom.header.stamp.nanosec = divmod(stamp_ns, NS)
    odom.pose.pose.position.z = z
    odom.pose.pose.orientation.w = 1.0
    return odom


def _answer(ros, recorder: Recorder, stamp_ns: int, timeout: float = 10.0):
    def found():
        return next((c for c in recorder.commands if stamp_of(c) == stamp_ns), None)

    assert ros.spin_until(lambda: found() is not None, timeout=timeout), f"no answer to {stamp_ns}"
    return found()


def test_odom_is_answered_with_the_module_states_of_its_stamp(
    ros, start_executable, tmp_path, plus
):
    """The controller alone (the test is its simulator): an /odom whose /module_states arrives
    after it waits for it (a module dead in that sample gets no thrust in the answer); an /odom
    whose /module_states never comes is answered when it is re-sent, with the newest one.
    """
    recorder = Recorder(ros)
    try:
        (ctrl,) = start_graph(
            start_executable, tmp_path, {"trajectory": "hover", "odom_timeout": 0.0}, None
        )
        recorder.publish_structure(plus, "plus-pair")
        assert ctrl.wait_for_output("controlling structure 'plus-pair'", 20.0)
        n, dead = plus.n, 1
        recorder.states_pub.publish(_states_msg("plus-pair", PERIOD_NS, n))
        assert ros.spin_until(lambda: ctrl.popen.poll() is None, 1.0)
        recorder.odom_pub.publish(_odom_msg(PERIOD_NS))
        assert _answer(ros, recorder, PERIOD_NS).thrust[dead] > 0.0
        # /odom t2 first: no answer until its /module_states (module 2 dead) arrives
        recorder.odom_pub.publish(_odom_msg(2 * PERIOD_NS))
        ros.spin_for(0.5)  # bounded wait for an answer that must not come
        assert all(stamp_of(c) != 2 * PERIOD_NS for c in recorder.commands)
        recorder.states_pub.publish(_states_msg("plus-pair", 2 * PERIOD_NS, n, dead))
        assert _answer(ros, recorder, 2 * PERIOD_NS).thrust[dead] == 0.0
        # /odom t3 without its /module_states: the re-sent /odom is answered (newest: dead)
        recorder.odom_pub.publish(_odom_msg(3 * PERIOD_NS))
        ros.spin_for(0.3)
        recorder.odom_pub.publish(_odom_msg(3 * PERIOD_NS))
        assert _answer(ros, recorder, 3 * PERIOD_NS).thrust[dead] == 0.0
        assert ctrl.wait_for_output("answered with the newest", 5.0)
    finally:
        recorder.close()


@pytest.mark.parametrize(
    "defect",
    ["empty arrays", "short arrays", "nan thrust", "health 7", "negative thrust"],
)
def test_a_rejected_module_states_never_switches_the_structure(
    ros, start_executable, tmp_path, plus, defect
):
    """Issue 16 item 8: with h1 flying and h2 pending, one /module_states of h2 that the
    controller would reject (wrong lengths, non-finite, a bad health code, a negative thrust)
    leaves it flying h1; a valid one of h2 switches it.
    """
    recorder = Recorder(ros)
    try:
        (ctrl,) = start_graph(
            start_executable, tmp_path, {"trajectory": "hover", "odom_timeout": 0.0}, None
        )
        tee = FlightStructure(
            load_inventory("five_equal"), np.array([[0, 0], [1, 0], [2, 0], [1, 1], [1, 2]]), 0.4
        )
        recorder.publish_structure(plus, "h1")
        assert ctrl.wait_for_output("controlling structure 'h1'", 20.0)
        recorder.states_pub.publish(_states_msg("h1", PERIOD_NS, plus.n))
        assert ros.spin_until(lambda: ctrl.popen.poll() is None, 1.0)
        recorder.odom_pub.publish(_odom_msg(PERIOD_NS))
        assert _answer(ros, recorder, PERIOD_NS).structure_id == "h1"
        recorder.publish_structure(tee, "h2")
        assert ctrl.wait_for_output("'h2' (5 modules", 10.0)  # pending
        bad = _states_msg("h2", 2 * PERIOD_NS, tee.n)
        if defect == "empty arrays":
            bad.tilt, bad.twist, bad.thrust, bad.available_max_thrust, bad.health = (
                [],
                [],
                [],
                [],
                [],
            )
        elif defect == "short arrays":
            bad.thrust = bad.thrust[:-1]
        elif defect == "nan thrust":
            bad.available_max_thrust[0] = float("nan")
        elif defect == "health 7":
            bad.health[0] = 7
        else:
            bad.available_max_thrust[0] = -1.0
        recorder.states_pub.publish(bad)
        assert ctrl.wait_for_output("rejected /module_states", 10.0)
        recorder.states_pub.publish(_states_msg("h1", 2 * PERIOD_NS, plus.n))
        recorder.odom_pub.publish(_odom_msg(2 * PERIOD_NS))
        assert _answer(ros, recorder, 2 * PERIOD_NS).structure_id == "h1"
        recorder.states_pub.publish(_states_msg("h2", 3 * PERIOD_NS, tee.n))
        assert ctrl.wait_for_output("controlling structure 'h2' (the simulator took it)", 10.0)
        recorder.odom_pub.publish(_odom_msg(3 * PERIOD_NS))
        assert _answer(ros, recorder, 3 * PERIOD_NS).structure_id == "h2"
        assert "Traceback" not in ctrl.output()
    finally:
        recorder.close()


def _fly_fault_run(ros, start_executable, tmp_path, plus, name: str, faults, seconds: float):
    recorder = Recorder(ros)
    processes = start_graph(
        start_executable,
        tmp_path,
        {**AGGRESSIVE, "use_sim_time": True},
        {**LOCKSTEP, "faults": faults},
        name=name,
    )
    try:
        recorder.publish_structure(plus, name)
        _wait_sim(ros, recorder, seconds, processes, timeout=120.0)
        stamps = {stamp_of(m) for m in recorder.states}
        assert ros.spin_until(
            lambda: stamps <= {stamp_of(c) for c in recorder.commands}, timeout=10.0
        )
    finally:
        for process in processes:
            process.stop()
    recorder.close()
    return recorder, processes


@pytest.mark.slow
def test_lockstep_runs_are_bit_identical_at_a_fault_instant(ros, start_executable, tmp_path, plus):
    """Two lockstep runs with a fault striking between two control instants: the commands of
    the periods around it are bitwise the same (the answer to /odom t_k uses exactly the
    /module_states of t_k, not whichever arrived first).
    """
    faults = [f"{plus.modules[1].id}:1.005:dead"]
    runs = [
        _fly_fault_run(ros, start_executable, tmp_path, plus, f"repeat{k}", faults, 1.6)[0]
        for k in range(2)
    ]
    commands = [{stamp_of(c): c for c in run.commands} for run in runs]
    common = sorted(set(commands[0]) & set(commands[1]))
    window = [s for s in common if 0.9 * NS <= s <= 1.2 * NS]
    assert len(window) >= 28, "the recorder missed the fault window"
    for stamp in common:
        a, b = commands[0][stamp], commands[1][stamp]
        assert (list(a.tilt), list(a.twist), list(a.thrust)) == (
            list(b.tilt),
            list(b.twist),
            list(b.thrust),
        ), f"commands differ at {stamp} ns"
    first_dead = min(stamp_of(s) for s in runs[0].states if s.health[1] == ModuleStateArray.DEAD)
    assert first_dead == 101 * PERIOD_NS  # the fault in (1.00, 1.01] shows at t = 1.01
    assert commands[0][first_dead].thrust[1] == 0.0  # answered around it at once


@pytest.mark.slow
@pytest.mark.parametrize(
    "faults",
    [["m2:0.3:dead", "m3:3.0:weak:0.5"], ["m2:0.3:stuck", "m3:3.0:dead"]],
    ids=["dead at take-off, weak mid-manoeuvre", "stuck at take-off, dead mid-manoeuvre"],
)
def test_faults_at_take_off_and_mid_manoeuvre_keep_every_command_within_its_availability(
    ros, start_executable, tmp_path, plus, faults
):
    recorder, processes = _fly_fault_run(
        ros, start_executable, tmp_path, plus, "faults", faults, 6.0
    )
    over, paired = recorder.over_limit()
    assert paired > 500 and over == 0
    assert any("dead" in s for s in recorder.statuses), recorder.statuses
    t, data = recorder.truth_arrays()
    assert data[-1, 2] > 0.5  # still flying
    assert "Traceback" not in "".join(p.output() for p in processes)


@pytest.mark.slow
def test_odom_cut_in_realtime_flies_the_open_loop_descent(ros, start_executable, tmp_path, plus):
    """The /odom cut in time_mode realtime, the controller on sim time as shipped.

    The test relays /odom to the controller and stops. The controller's failsafe commands carry
    the simulator's time, are accepted, and fly the structure down open-loop to a soft
    touchdown. (In lockstep the simulator waits for each answer by design: nothing to cut.)
    """
    recorder = Recorder(ros)
    relay = {"on": True}
    relay_pub = ros.node.create_publisher(Odometry, "odom_relay", 10)

    def forward(msg: Odometry) -> None:
        if relay["on"]:
            relay_pub.publish(msg)

    relay_sub = ros.node.create_subscription(Odometry, "odom", forward, 10)
    try:
        processes = start_graph(
            start_executable,
            tmp_path,
            {"trajectory": "hover", "use_sim_time": True},
            {"time_mode": "realtime", "marker_rate": 0.0, "seed": 3},
            controller_remaps=["odom:=odom_relay"],
        )
        sim = processes[0]
        recorder.publish_structure(plus, "plus-cut")
        _wait_sim(ros, recorder, 3.0, processes)

        def hovering() -> bool:  # cut in the flight phase, at rest at 1 m (not mid-climb)
            _, rows = recorder.truth_arrays()
            return (
                recorder.phases()[-1:] == ["flight"]
                and abs(rows[-1, 2] - 1.0) < 0.03
                and abs(rows[-1, 5]) < 0.05
            )

        assert ros.spin_until(hovering, timeout=60.0), recorder.truth_arrays()[1][-1]
        relay["on"] = False
        cut = recorder.sim_time()
        assert ros.spin_until(
            lambda: any("failsafe: no /odom for more than 0.2 s" in s for s in recorder.statuses),
            timeout=10.0,
        ), recorder.statuses[-3:]
        t, data = recorder.truth_arrays()
        assert data[t >= cut][0, 2] > 0.9  # it was hovering at 1 m at the cut

        def down() -> bool:
            times, rows = recorder.truth_arrays()
            return bool(np.any(rows[times > cut + 1.0, 2] <= 1e-3))

        assert ros.spin_until(down, timeout=30.0), recorder.truth_arrays()[1][-1]
        t, data = recorder.truth_arrays()
        after = data[t > cut]
        contact = int(np.argmax(after[:, 2] <= 1e-3))
        # a soft touchdown: the world vertical speed (the lateral drift of an open-loop
        # descent is not judged: nothing measures it)
        assert max(-after[contact - 1, 5], -after[contact, 5]) < 0.5
        assert (t[t > cut][contact] - cut) > 2.0  # a descent, not a drop (free fall: 0.45 s)
        stamps = [stamp_of(c) for c in recorder.commands if stamp_of(c) > cut * NS]
        assert stamps, "no failsafe command after the cut"
        assert "rejected /module_commands" not in sim.output()
    finally:
        ros.node.destroy_subscription(relay_sub)
        ros.node.destroy_publisher(relay_pub)
        recorder.close()
