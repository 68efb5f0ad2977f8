"""Safe actions split by physics and the open-loop descent (modquad_ctrl.safe_actions), and
the status / diagnostics record (modquad_ctrl.supervision).
"""

import numpy as np
import pytest

from modquad_common.body_state import make_state
from modquad_common.geometry import GRAVITY, quaternion_to_rotation, skew
from modquad_common.structure import allocation_matrix
from modquad_ctrl.fault_tolerant import FaultStatus
from modquad_ctrl.flight_phases import FlightPhase, PhaseSettings
from modquad_ctrl.safe_actions import (
    BLIND_HEIGHT_MARGIN,
    BLIND_RAMP_DOWN,
    BlindDescent,
    LevelHoverAllocation,
    line_distance,
)
from modquad_ctrl.supervision import ERROR, FlightReport, OK, WARN

LINE = np.array([[-0.4, 0.0, 0.0], [0.0, 0.0, 0.0], [0.4, 0.0, 0.0]])


def test_line_distance():
    assert line_distance(LINE) == pytest.approx(0.0, abs=1e-12)
    assert line_distance(LINE + [0.0, 0.1, 0.0]) == pytest.approx(0.1)
    assert line_distance(np.array([[0.3, 0.4, 0.0]])) == pytest.approx(0.5)


def test_a_level_hover_exists_only_with_the_mass_centre_on_the_line():
    weight = 10.0 * GRAVITY
    assert LevelHoverAllocation.for_modules(LINE, np.zeros(6), weight) is not None
    assert LevelHoverAllocation.for_modules(LINE + [0, 0.1, 0], np.zeros(6), weight) is None
    # a stuck module's push can restore it: its torque about x balanced by an offset line
    offset = LINE + [0.0, 0.1, 0.0]
    stuck = np.array([0.0, 0.0, 30.0, 30.0 * -0.1, 0.0, 0.0])  # (0, -0.1, 0) pushing up
    assert LevelHoverAllocation.for_modules(offset, stuck, weight) is None
    balanced = np.array([0.0, 0.0, 0.0, -weight * 0.1, 0.0, 0.0])  # what tau_x = 0.1 f_z needs
    assert LevelHoverAllocation.for_modules(offset, balanced, weight) is not None


def test_level_hover_allocation_gives_the_projection_within_the_limits():
    hover = LevelHoverAllocation.for_modules(LINE, np.zeros(6), 98.1)
    assert hover is not None and hover.basis.shape == (6, 5)
    demand = np.array([1.0, -2.0, 98.1, 0.7, 0.3, -0.2])  # roll torque 0.7: not on the line
    forces = hover.allocate(demand, np.full(3, 60.0))
    wrench = allocation_matrix(LINE) @ forces.ravel()
    expected = demand.copy()
    expected[3] = 0.0  # the torque about the line is dropped
    np.testing.assert_allclose(wrench, expected, atol=1e-6)
    assert np.all(np.linalg.norm(forces, axis=1) <= 60.0 + 1e-9)
    # out of reach: the largest reachable fraction of it, within the limits
    forces = hover.allocate(3 * demand, np.full(3, 60.0))
    assert np.all(np.linalg.norm(forces, axis=1) <= 60.0 + 1e-9)
    wrench = allocation_matrix(LINE) @ forces.ravel()
    fraction = wrench[2] / (3 * demand[2])
    assert 0.5 < fraction < 1.0
    np.testing.assert_allclose(wrench[[0, 1, 2, 4, 5]], fraction * 3 * expected[[0, 1, 2, 4, 5]])


def test_blind_descent_profile_and_ramp_down():
    settings = PhaseSettings()
    state = make_state((0.0, 0.0, 1.0), (0.0, 0.0, 0.1))  # climbing: stopped, not continued
    blind = BlindDescent.start(state, settings)
    assert blind.speed == pytest.approx(0.1)
    mass, dt, inertia = 10.0, 0.01, np.diag([1.0, 1.0, 2.0])
    lifts = []
    trim = np.array([1.0, 0.0, 5.0])  # what the integral had learned
    while not blind.down:
        wrench = blind.wrench(mass, GRAVITY, inertia, dt, trim)
        np.testing.assert_array_equal(wrench[3:], 0.0)  # nothing to take back: no torque
        lifts.append(wrench[0:3])
        assert len(lifts) < 2000
    lifts = np.array(lifts)
    weight = mass * GRAVITY
    assert lifts[0, 2] == pytest.approx(weight - mass * settings.landing_acceleration + 5.0)
    assert lifts[0, 0] == pytest.approx(1.0)
    steady = lifts[len(lifts) // 2]
    assert steady[2] == pytest.approx(weight + 5.0)  # at the touchdown speed
    assert np.all(lifts[:, 2] <= weight + 5.0 + 1e-9)
    np.testing.assert_allclose(lifts[-1], 0.0, atol=1e-9)  # ramped down
    # 1 m at 0.2 m/s, 0.1 m + the margin of 1 m below the ground, then the ramp
    duration = len(lifts) * dt
    below = 1.0 + settings.landing_floor + BLIND_HEIGHT_MARGIN * 1.0
    assert duration == pytest.approx(below / 0.2 + BLIND_RAMP_DOWN, abs=0.5)


def _fly_blind(controller, state, tracking, calls):
    """Touchdown (vertical speed m/s, tilt rad, s after the last good state) of a rigid body
    (the controller's M and J, gyroscopic term included, 1 ms steps) that holds each command's
    allocated wrench until the next: ``tracking`` (the last tracking answer) through the
    silence, then ``controller.blind`` called at the times ``calls`` (s after the state).
    """
    params = controller.params
    mass, inertia = params.mass, params.inertia
    position, velocity = state[0:3].copy(), state[3:6].copy()
    rotation, rates = quaternion_to_rotation(state[6:10]), state[10:13].copy()
    wrench, sent, t, step = tracking.allocation.wrench, 0.0, 0.0, 1e-3
    pending = list(calls)
    while position[2] > 0.0:
        if pending and t >= pending[0] - 1e-12:
            wrench = controller.blind(t - sent).allocation.wrench
            sent = t
            pending.pop(0)
        velocity = velocity + step * (rotation @ wrench[0:3] / mass - [0.0, 0.0, GRAVITY])
        position = position + step * velocity
        spin = wrench[3:6] - np.cross(rates, inertia @ rates)
        rates = rates + step * np.linalg.solve(inertia, spin)
        angle = rates * step
        rotation = rotation @ (np.eye(3) + skew(angle) + 0.5 * skew(angle) @ skew(angle))
        u, _, vt = np.linalg.svd(rotation)
        rotation = u @ vt
        t += step
        assert t < 30.0, "no touchdown"
    return float(-velocity[2]), float(np.arccos(np.clip(rotation[2, 2], -1.0, 1.0))), t


@pytest.mark.parametrize("late", [False, True])
def test_blind_descent_lands_softly_when_its_calls_are_late(late):
    """The /odom-cut failsafe fed late, irregular clock ticks (a loaded computer: the timer
    fires 0.25 s after the last state instead of 0.2, then every 10 to 250 ms): the estimate
    advances over the time each command was in force, so the descent keeps the touchdown
    speed, and the torque the last tracking command kept applying through the silence is
    taken back (it was held with no torque: the structure went on turning, tilted by ~20 deg
    and hit the ground at > 0.5 m/s in the DDS test under load).
    """
    from modquad_common.inventory import load_inventory
    from modquad_common.structure import FlightStructure
    from modquad_ctrl.controller import Controller, ControlParams
    from modquad_ctrl.trajectories import Hover

    plus = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])
    structure = FlightStructure(load_inventory("five_equal"), plus, 0.4)
    controller = Controller(ControlParams.from_structure(structure))
    # hovering at 1 m, the last /odom with the rates its noise gives: the answer's damping
    # torque is what the vehicle then holds, open-loop, until the failsafe's first command
    state = make_state((0.0, 0.0, 1.0), rates=(0.03, -0.02, 0.05))
    tracking = controller.step(state, Hover((0.0, 0.0, 1.0)).sample(0.0), 0.01)
    assert np.linalg.norm(tracking.allocation.wrench[3:6]) > 0.1  # N m held through the cut
    rng = np.random.default_rng(15)
    if late:
        gaps = rng.uniform(0.01, 0.25, 200)
        calls = 0.25 + np.concatenate([[0.0], np.cumsum(gaps)])
    else:
        calls = 0.2 + 0.01 * np.arange(2000)
    speed, tilt, t = _fly_blind(controller, state, tracking, calls)
    settings = PhaseSettings()
    assert speed < settings.touchdown_speed + 0.05  # m/s: the soft touchdown
    assert tilt < np.radians(2.0)
    assert t > 1.0 / settings.touchdown_speed * 0.8  # a descent at that speed, not a drop


def test_report_levels_text_and_state_key():
    healthy = FlightReport("s1", FlightPhase.FLIGHT, FaultStatus.OK, "healthy")
    assert healthy.level == OK and healthy.status_text == "ok; healthy"
    takeoff = FlightReport("s1", FlightPhase.TAKEOFF, FaultStatus.OK, "healthy")
    assert takeoff.status_text == "ok; healthy; takeoff"
    governed = FlightReport("s1", FlightPhase.FLIGHT, FaultStatus.OK, "healthy", 1.0, 0.7)
    assert governed.level == WARN and governed.key() != healthy.key()
    # a number that moves is not the state: two governed periods have the same key
    again = FlightReport("s1", FlightPhase.FLIGHT, FaultStatus.OK, "healthy", 1.0, 0.6, 0.6)
    assert again.key() == governed.key()
    cut = FlightReport(
        "s1",
        FlightPhase.FLIGHT,
        FaultStatus.UNDER_ACTUATED,
        "module m2 dead",
        safe_action="thrust cut",
        under_actuated_reason="the usable modules are collinear",
    )
    assert cut.level == ERROR
    assert cut.status_text == (
        "under_actuated; module m2 dead; the usable modules are collinear: thrust cut "
        "(safe action)"
    )
    blind = FlightReport(
        "s1",
        FlightPhase.FLIGHT,
        FaultStatus.OK,
        "healthy",
        failsafe="no /odom for more than 0.2 s",
    )
    assert blind.level == ERROR and blind.status_text.endswith(
        "failsafe: no /odom for more than 0.2 s"
    )
    values = dict(governed.values())
    assert list(values) == [
        "phase",
        "airborne",
        "allocation_status",
        "reference_scale",
        "governor_scale",
        "governor_min_scale",
        "modules",
        "safe_action",
        "failsafe",
        "structure_id",
    ]
    assert values["airborne"] == "true" and values["governor_scale"] == "0.700"
    assert (
        dict(FlightReport("s", FlightPhase.LANDED, FaultStatus.OK, "h").values())["airborne"]
        == "false"
    )
