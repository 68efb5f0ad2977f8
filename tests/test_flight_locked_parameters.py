"""Flight-safety of parameters over DDS (issue 16 items 6-7): the installed nodes in lockstep.

A local peer sets parameters of the hovering pair with the standard parameter services (what
``ros2 param set`` calls). The three controller changes of issue 16 item 7 -- gain_mode fixed +
feedforward_model nominal + nominal_mass 0.01 at once, attitude_frequency 100,
position_frequency 50 -- each brought z to 0 within 6 s; now each is refused (on the ground by
the rules of :mod:`modquad_ctrl.flight_safety`, in the air also as flight-locked) and the
structure keeps its height. Item 6: nominal_inertia [1e308]*3 is refused element-wise and the
flight goes on. The simulator's attitude noise is bounded (at most 0.1 rad).

Every wait has a wall-clock deadline; the processes are always stopped
(conftest.start_executable).
"""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.ros  # every test here talks DDS to installed nodes
rclpy = pytest.importorskip("rclpy")
pytest.importorskip("modquad_msgs.msg")

from flight_graph import Recorder, start_graph  # noqa: E402
from rclpy.client import Client  # noqa: E402
from rclpy.parameter import Parameter, parameter_value_to_python  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from modquad_common.inventory import load_inventory  # noqa: E402
from modquad_common.structure import FlightStructure  # noqa: E402
from modquad_ctrl.flight_safety import (  # noqa: E402
    FEEDFORWARD_MASS_FRACTION,
    frequency_limit,
)
from modquad_sim.sensors import MAX_ATTITUDE_STD  # noqa: E402

PLUS = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])
LOCKSTEP = {"time_mode": "lockstep", "marker_rate": 0.0, "seed": 3}
#: The changes of issue 16 item 7, each set atomically (one request).
ITEM_7_CHANGES = (
    (
        Parameter("gain_mode", value="fixed"),
        Parameter("feedforward_model", value="nominal"),
        Parameter("nominal_mass", value=0.01),
    ),
    (Parameter("attitude_frequency", value=100.0),),
    (Parameter("position_frequency", value=50.0),),
)
#: s of sim time each change had to bring the hover to the ground (issue 16 item 7).
FALL_TIME = 6.0
HEIGHT = 1.0


@pytest.fixture(scope="module")
def plus():
    return FlightStructure(load_inventory("five_equal"), PLUS, 0.4)


def _set(ros, client: AsyncParameterClient, parameters) -> tuple[bool, str]:
    """(successful, reason) of one atomic set."""
    future = client.set_parameters_atomically(list(parameters))
    assert ros.spin_until(future.done, timeout=20.0), "no answer from the parameter service"
    result = future.result().result
    return result.successful, result.reason


def _get(ros, client: AsyncParameterClient, name: str):
    future = client.get_parameters([name])
    assert ros.spin_until(future.done, timeout=20.0)
    return parameter_value_to_python(future.result().values[0])


def _close(parameters: AsyncParameterClient) -> None:
    """Destroy the service clients of ``parameters`` (it has no destroy of its own)."""
    for client in [v for v in vars(parameters).values() if isinstance(v, Client)]:
        parameters.node.destroy_client(client)


def _wait_sim(ros, recorder: Recorder, seconds: float, processes) -> None:
    reached = ros.spin_until(lambda: recorder.sim_time() >= seconds, timeout=90.0)
    logs = "\n".join(p.output()[-2000:] for p in processes)
    assert reached, f"sim time reached only {recorder.sim_time():.2f} s\n{logs}"


def test_item_7_changes_are_refused_and_the_hover_keeps_its_height(
    ros, start_executable, tmp_path, plus
):
    recorder = Recorder(ros)
    controller = AsyncParameterClient(ros.node, "controller_node")
    simulator = AsyncParameterClient(ros.node, "simulator_node")
    try:
        processes = start_graph(
            start_executable,
            tmp_path,
            {"trajectory": "hover", "height": HEIGHT, "auto_takeoff": False},
            LOCKSTEP,
        )
        for client in (controller, simulator):
            assert client.wait_for_services(timeout_sec=20.0)
        recorder.publish_structure(plus, "plus-locked")
        _wait_sim(ros, recorder, 0.5, processes)
        assert set(recorder.phases()) == {"on_ground"}
        # on the ground: a safe change is taken, the item-7 changes are refused by the rules
        assert _set(ros, controller, [Parameter("position_frequency", value=2.5)]) == (True, "")
        assert _set(ros, controller, [Parameter("position_frequency", value=2.0)])[0]
        reasons = [_set(ros, controller, change) for change in ITEM_7_CHANGES]
        assert not any(ok for ok, _ in reasons), reasons
        assert f"at most {FEEDFORWARD_MASS_FRACTION:.0%}" in reasons[0][1]
        for (_, reason), loop in zip(reasons[1:], ("attitude", "position"), strict=True):
            assert f"the {loop} loop would run at" in reason
            assert f"above {frequency_limit():.3g} rad/s" in reason
        # a nominal model near the structure's (mass within 10 %) is one it can fly
        fine = (
            Parameter("feedforward_model", value="nominal"),
            Parameter("nominal_inertia", value=[float(j) for j in np.diag(plus.inertia)]),
            Parameter("nominal_mass", value=plus.total_mass * (1 - FEEDFORWARD_MASS_FRACTION / 2)),
        )
        ok, reason = _set(ros, controller, fine)
        assert ok, reason
        assert _set(ros, controller, [Parameter("feedforward_model", value="true")])[0]

        takeoff = ros.node.create_client(Trigger, "takeoff")
        try:
            response = ros.call(takeoff, Trigger.Request(), 10.0)
        finally:
            ros.node.destroy_client(takeoff)
        assert response.success, response.message
        _wait_sim(ros, recorder, recorder.sim_time() + 5.0, processes)
        t, data = recorder.truth_arrays()
        assert abs(data[-1, 2] - HEIGHT) < 0.05  # hovering at 1 m
        assert recorder.phases()[-1] == "flight"

        # airborne: each item-7 change, item 6's inertia and even a safe change are refused
        changed = recorder.sim_time()
        for change in ITEM_7_CHANGES:
            ok, reason = _set(ros, controller, change)
            assert not ok and "flight-locked" in reason, reason
        ok, reason = _set(ros, controller, [Parameter("nominal_inertia", value=[1e308] * 3)])
        assert not ok and reason.startswith("nominal_inertia[0] must be finite and in"), reason
        ok, reason = _set(ros, controller, [Parameter("position_frequency", value=2.5)])
        assert not ok and "position_frequency is flight-locked" in reason, reason
        assert _get(ros, controller, "position_frequency") == 2.0
        assert _get(ros, controller, "gain_mode") == "scaled"
        # the simulator's world parameters: plausible ranges, not flight-locked
        ok, _ = _set(ros, simulator, [Parameter("attitude_noise_std", value=1.0)])
        assert not ok
        ok, _ = _set(
            ros, simulator, [Parameter("attitude_noise_std", value=MAX_ATTITUDE_STD / 10)]
        )
        assert ok

        _wait_sim(ros, recorder, changed + FALL_TIME + 1.0, processes)
        t, data = recorder.truth_arrays()
        after = data[t >= changed]
        assert after.shape[0] > 100 * FALL_TIME  # every period of the window flown
        # keeps its height (the changes brought z to 0 within 6 s)
        assert np.abs(after[:, 2] - HEIGHT).max() < 0.1, after[:, 2].min()
        assert recorder.phases()[-1] == "flight"
        for process in processes:
            assert process.popen.poll() is None
            assert "Traceback" not in process.output()
    finally:
        _close(controller)
        _close(simulator)
        recorder.close()
