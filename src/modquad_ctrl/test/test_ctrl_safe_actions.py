"""Safe actions split by physics and the open-loop descent (modquad_ctrl.safe_actions), and
the status / diagnostics record (modquad_ctrl.supervision).
"""

import numpy as np
import pytest

from modquad_common.body_state import make_state
from modquad_common.geometry import GRAVITY
from modquad_common.structure import allocation_matrix
from modquad_ctrl.fault_tolerant import FaultStatus
from modquad_ctrl.flight_phases import FlightPhase, PhaseSettings
from modquad_ctrl.safe_actions import (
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
    state = make_state((0.0, 0.0, 1.0), (0.0, 0.0, 0.1))  # climbing: not continued
    blind = BlindDescent.start(state, settings)
    assert blind.speed == 0.0
    mass, dt = 10.0, 0.01
    lifts = []
    trim = np.array([1.0, 0.0, 5.0])  # what the integral had learned
    while not blind.down:
        lifts.append(blind.wrench(mass, GRAVITY, dt, trim)[0:3])
        assert len(lifts) < 2000
    lifts = np.array(lifts)
    weight = mass * GRAVITY
    assert lifts[0, 2] == pytest.approx(weight - mass * settings.landing_acceleration + 5.0)
    assert lifts[0, 0] == pytest.approx(1.0)
    steady = lifts[len(lifts) // 2]
    assert steady[2] == pytest.approx(weight + 5.0)  # at the touchdown speed
    assert np.all(lifts[:, 2] <= weight + 5.0 + 1e-9)
    np.testing.assert_allclose(lifts[-1], 0.0, atol=1e-9)  # ramped down
    # 1 m at 0.2 m/s, 0.1 m below the ground, then the ramp
    duration = len(lifts) * dt
    assert duration == pytest.approx(1.1 / 0.2 + BLIND_RAMP_DOWN, abs=0.5)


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
