"""Flight phases, the take-off climb and the landing profile (modquad_ctrl.flight_phases)."""

import math

import numpy as np
import pytest

from modquad_common.body_state import make_state
from modquad_ctrl.flight_phases import (
    ClimbOffset,
    DescentProfile,
    FlightPhase,
    FlightPhaseError,
    MAX_DESCENT_SPEED,
    MAX_TOUCHDOWN_SPEED,
    PhaseSettings,
    PhaseTracker,
    smoothstep,
    yaw_of,
)
from modquad_ctrl.trajectories import euler_quaternion

DT = 0.01
WEIGHT = 100.0


def _state(z: float, vz: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    return make_state((0.0, 0.0, z), (0.0, 0.0, vz), euler_quaternion(0.0, 0.0, yaw))


def test_airborne_phases():
    assert {p for p in FlightPhase if p.airborne} == {
        FlightPhase.TAKEOFF,
        FlightPhase.FLIGHT,
        FlightPhase.LANDING,
    }
    assert all(p.idle != p.airborne for p in FlightPhase)


@pytest.mark.parametrize(
    "kwargs, reason",
    [
        ({"descent_speed": MAX_DESCENT_SPEED + 0.01}, "descent_speed"),
        ({"touchdown_speed": MAX_TOUCHDOWN_SPEED + 0.01}, "touchdown_speed"),
        ({"touchdown_speed": 0.3, "descent_speed": 0.2}, "must not exceed"),
        ({"liftoff_height": 0.02, "contact_height": 0.03}, "must exceed"),
        ({"ground_height": math.nan}, "ground_height"),
        ({"blend_time": 0.0}, "blend_time"),
    ],
)
def test_bad_settings_are_named(kwargs, reason):
    with pytest.raises(FlightPhaseError, match=reason):
        PhaseSettings(**kwargs)


def test_take_off_flight_land_sequence_from_the_odometry_and_the_lift():
    """The machine's transitions on a synthetic flight: on the ground (auto take-off) the first
    state starts the take-off; lift-off at liftoff_height starts the blend; flight once the blend
    and the climb are done; a landing request starts the descent; contact with a lift below the
    weight for touchdown_time is the touchdown.
    """
    tracker = PhaseTracker(PhaseSettings())
    assert tracker.update(_state(0.0), 0.0, WEIGHT, DT, (0.0, 0.0, 1.0)) is FlightPhase.TAKEOFF
    assert tracker.blend == 0.0 and not tracker.lifted_off
    climb = tracker.climb
    assert climb is not None and climb.duration == pytest.approx(1.5 * 1.0 / 0.5)
    # still on the ground with the lift above the weight: no lift-off yet, blend stays 0
    assert tracker.update(_state(0.02), 1.2 * WEIGHT, WEIGHT, DT) is FlightPhase.TAKEOFF
    assert tracker.blend == 0.0
    tracker.update(_state(0.06), 1.2 * WEIGHT, WEIGHT, DT)
    assert tracker.lifted_off and 0.0 < tracker.blend < 1.0
    phases = [tracker.update(_state(0.5), WEIGHT, WEIGHT, DT) for _ in range(400)]
    assert phases[0] is FlightPhase.TAKEOFF and phases[-1] is FlightPhase.FLIGHT
    first_flight = phases.index(FlightPhase.FLIGHT)
    # the climb (3 s from the request) outlasts the 1 s blend
    assert (first_flight + 3) * DT == pytest.approx(3.0, abs=0.02)
    assert tracker.blend == 1.0 and tracker.climb is None
    assert tracker.request_takeoff() is not None  # already airborne
    assert tracker.request_land() is None
    assert tracker.update(_state(0.5), WEIGHT, WEIGHT, DT) is FlightPhase.LANDING
    assert tracker.request_land() == "already landing"
    # contact with the weight still carried is no touchdown; below it for 0.1 s is
    assert tracker.update(_state(0.01), WEIGHT, WEIGHT, DT) is FlightPhase.LANDING
    phases = [tracker.update(_state(0.01), 0.5 * WEIGHT, WEIGHT, DT) for _ in range(10)]
    assert phases[-2] is FlightPhase.LANDING and phases[-1] is FlightPhase.LANDED
    assert tracker.blend == 0.0 and tracker.descent is None
    assert tracker.request_land() is not None
    assert tracker.request_takeoff() is None
    assert tracker.update(_state(0.0), 0.0, WEIGHT, DT) is FlightPhase.TAKEOFF


def test_without_auto_takeoff_it_waits_on_the_ground():
    tracker = PhaseTracker(PhaseSettings(auto_takeoff=False))
    for _ in range(5):
        assert tracker.update(_state(0.0), 0.0, WEIGHT, DT) is FlightPhase.ON_GROUND
    assert not tracker.airborne
    assert tracker.request_takeoff() is None
    assert tracker.update(_state(0.0), 0.0, WEIGHT, DT) is FlightPhase.TAKEOFF


def test_a_first_state_in_the_air_is_flight_with_the_full_reference():
    tracker = PhaseTracker(PhaseSettings())
    assert tracker.update(_state(1.0), 0.0, WEIGHT, DT) is FlightPhase.FLIGHT
    assert tracker.blend == 1.0 and tracker.lifted_off


def test_landing_aborts_a_take_off_still_on_the_ground():
    tracker = PhaseTracker(PhaseSettings())
    tracker.update(_state(0.0), 0.0, WEIGHT, DT, (0.0, 0.0, 1.0))
    assert tracker.request_land() is None
    assert tracker.update(_state(0.0), 0.0, WEIGHT, DT) is FlightPhase.LANDED


def test_base_yaw_is_the_ground_yaw_at_take_off():
    tracker = PhaseTracker(PhaseSettings())
    tracker.update(_state(0.0, yaw=0.7), 0.0, WEIGHT, DT)
    assert tracker.base_yaw == pytest.approx(0.7)
    assert yaw_of(tracker.base_quaternion()) == pytest.approx(0.7)


def test_smoothstep():
    assert smoothstep(-1.0) == 0.0 and smoothstep(2.0) == 1.0
    assert smoothstep(0.5) == pytest.approx(0.5)


def test_climb_offset_starts_where_the_structure_is_and_decays_with_consistent_derivatives():
    climb = ClimbOffset.towards((0.0, 0.0, 0.0), (1.0, 0.0, 2.0), PhaseSettings())
    offset, rate, curvature = climb.sample()
    np.testing.assert_allclose(offset, [-1.0, 0.0, -2.0])
    np.testing.assert_allclose(rate, 0.0)
    assert curvature[2] > 0.0  # pushes up at once: the lift-off
    # numeric derivatives of the offset agree with the analytic ones
    h = 1e-4
    climb.elapsed = 0.4 * climb.duration
    o0, v0, a0 = climb.sample()
    climb.elapsed += h
    o1, v1, _ = climb.sample()
    np.testing.assert_allclose((o1 - o0) / h, v0, rtol=1e-3, atol=1e-6)
    np.testing.assert_allclose((v1 - v0) / h, a0, rtol=1e-3, atol=1e-6)
    speeds = []
    climb.elapsed = 0.0
    while not climb.done:
        speeds.append(np.linalg.norm(climb.sample()[1]))
        climb.advance(DT)
    assert max(speeds) <= PhaseSettings().climb_speed + 1e-9
    np.testing.assert_allclose(climb.sample()[0], 0.0, atol=1e-12)


def test_descent_profile_keeps_its_speed_limits_and_stops_below_the_ground():
    settings = PhaseSettings()
    profile = DescentProfile(np.array([0.0, 0.0, 3.0]), 0.0)
    heights, speeds, accelerations = [], [], []
    for _ in range(3000):
        profile.advance(DT, settings)
        heights.append(profile.position[2])
        speeds.append(profile.speed)
        accelerations.append(profile.acceleration)
    assert min(speeds) >= -settings.descent_speed - 1e-12
    assert max(np.abs(accelerations)) <= settings.landing_acceleration + 1e-6
    # at the ground the reference is at the touchdown speed (within one acceleration step)
    k = int(np.argmax(np.array(heights) <= settings.ground_height))
    assert -speeds[k] == pytest.approx(settings.touchdown_speed, abs=0.02)
    assert heights[-1] == pytest.approx(settings.ground_height - settings.landing_floor)
    assert speeds[-1] == 0.0
