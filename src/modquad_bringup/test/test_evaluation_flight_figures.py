"""``flight_figures`` and ``flight_traces`` on a synthetic flight whose every figure is known by
hand, and the input checks of the flight metrics (issue 20).

The synthetic flight: a level 2 x 2 square of four equal modules (mass centre on the module
centroid, so the hover part of the energy is (M g)^2 / 4 per sample at any attitude), 10 s at
100 Hz, take-off window from t = 2 s (sample 200 on). Before it: 1 m of position error, 0.5 rad
of attitude error about x, every module at 0.5 M g / 4; after it: 0.1 m, 0.05 rad, every module
at 1.1 M g / 4. The velocity and rate columns of the state and the gimbal angles of the
actuators hold other numbers, so reading a wrong column changes a figure.

Each test's docstring names the bug it was written to catch (checked by planting it).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from modquad_bringup.evaluation.flight_metrics import (
    energy_split,
    EnergySplit,
    flight_figures,
    flight_traces,
    FlightFigures,
    FlightMetricsError,
    gravity_in_structure_frame,
    hover_energy_per_sample,
    rms,
    saturated_samples,
)
from modquad_common.geometry import GRAVITY
from modquad_common.inventory import load_inventory
from modquad_common.structure import FlightStructure
from modquad_ctrl.allocation import MinNormAllocator
from modquad_sim.metrics import SATURATION_FRACTION

RATE = 100.0
SAMPLES = 1000
TAKEOFF_SAMPLE = 200
SQUARE = np.array([[0, 0], [1, 0], [0, 1], [1, 1]])


@pytest.fixture(scope="module")
def square():
    return FlightStructure(load_inventory("five_equal")[:4], SQUARE, 0.4)


def about_x(angle: float) -> np.ndarray:
    return np.array([math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0])


def synthetic_flight(structure: FlightStructure) -> SimpleNamespace:
    """The flight of the module docstring, with the fields flight_figures / flight_traces read
    of a RunResult.
    """
    times = np.arange(SAMPLES) / RATE
    before = np.arange(SAMPLES) < TAKEOFF_SAMPLE
    reference_positions = np.column_stack(
        [np.linspace(0, 3, SAMPLES), np.ones(SAMPLES), 2.0 + times]
    )
    offset = np.where(before, 1.0, 0.1)
    states = np.zeros((SAMPLES, 13))
    states[:, 0:3] = reference_positions + offset[:, None] * np.array([0.6, 0.0, 0.8])
    states[:, 3:6] = 7.0  # velocities: not an error of anything
    states[:, 6:10] = np.where(before[:, None], about_x(0.5), about_x(0.05))
    states[:, 10:13] = -3.0  # body rates
    hover_thrust = structure.total_mass * GRAVITY / 4
    actuators = np.zeros((SAMPLES, 4, 3))
    actuators[:, :, 0] = 0.3  # tilt, rad
    actuators[:, :, 1] = -0.2  # twist, rad
    actuators[:, :, 2] = np.where(before, 0.5, 1.1)[:, None] * hover_thrust
    # saturation: 3 samples before the window and 2 in it, one module at its max thrust each
    for k in (10, 11, 150, 500, 900):
        actuators[k, k % 4, 2] = structure.max_thrusts[k % 4]
    over_limit = np.zeros(SAMPLES, dtype=bool)
    over_limit[[5, 300, 301, 999]] = True
    governor_scales = np.ones(SAMPLES)
    governor_scales[[100, 600]] = [0.7, 0.4]
    return SimpleNamespace(
        times=times,
        states=states,
        reference_positions=reference_positions,
        reference_quaternions=np.tile([1.0, 0.0, 0.0, 0.0], (SAMPLES, 1)),
        actuators=actuators,
        lift_off_time=0.35,
        over_limit=over_limit,
        governor_scales=governor_scales,
    )


def test_flight_figures_of_a_synthetic_flight_by_hand(square):
    """Catches the take-off window lost from a windowed figure (attitude RMS over the whole
    flight, position RMS, energy of every sample), the window's end sample dropped (``>``
    for ``>=`` at t = takeoff), a state or actuator column misread, the hover part of the
    energy taken over the whole flight, the sample rate inverted, and the counts
    (saturated samples over the whole flight, over-limit samples, governor minimum) mixed up.
    """
    flight = synthetic_flight(square)
    takeoff = flight.times[TAKEOFF_SAMPLE]
    figures = flight_figures(flight, square, takeoff)
    assert isinstance(figures, FlightFigures)
    window = SAMPLES - TAKEOFF_SAMPLE  # 800 samples
    assert figures.attitude_rms == pytest.approx(0.05, rel=1e-9)
    assert figures.position_rms == pytest.approx(0.1, rel=1e-9)
    assert figures.position_rms_all == pytest.approx(
        math.sqrt((TAKEOFF_SAMPLE * 1.0 + window * 0.01) / SAMPLES), rel=1e-9
    )
    hover = (square.total_mass * GRAVITY) ** 2 / 4  # N^2 per sample
    thrust = 1.1 * square.total_mass * GRAVITY / 4
    saturated_in_window = sum(square.max_thrusts[k % 4] ** 2 - thrust**2 for k in (500, 900))
    total = window * 4 * thrust**2 + saturated_in_window
    energy = figures.energy
    assert energy.sample_rate == pytest.approx(RATE, rel=1e-9)
    assert energy.total_sum == pytest.approx(total, rel=1e-9)
    assert energy.hover_sum == pytest.approx(window * hover, rel=1e-9)
    assert energy.rest_sum == pytest.approx(total - window * hover, rel=1e-9)
    assert energy.total_integral == pytest.approx(total / RATE, rel=1e-9)
    assert energy.hover_integral == pytest.approx(window * hover / RATE, rel=1e-9)
    assert energy.rest_integral == pytest.approx((total - window * hover) / RATE, rel=1e-9)
    assert figures.saturated_samples == 5  # whole flight
    assert figures.over_limit_samples == 4
    assert figures.governor_min_scale == 0.4
    assert figures.lift_off_time == 0.35
    assert figures.takeoff == takeoff and isinstance(figures.takeoff, float)


def test_flight_traces_of_a_synthetic_flight_by_hand(square):
    """Catches the traces' errors misread (a state column, the reference, the norm's axis) and
    the energy above hover counted before the take-off (or from the sample after it), with the
    wrong sign, without the hover part or with the wrong step dt.
    """
    flight = synthetic_flight(square)
    takeoff = flight.times[TAKEOFF_SAMPLE]
    traces = flight_traces(flight, square, takeoff)
    before = slice(0, TAKEOFF_SAMPLE)
    after = slice(TAKEOFF_SAMPLE, None)
    np.testing.assert_array_equal(traces.times, flight.times)
    np.testing.assert_allclose(traces.position_error[before], 1.0, rtol=1e-9)
    np.testing.assert_allclose(traces.position_error[after], 0.1, rtol=1e-9)
    np.testing.assert_allclose(traces.attitude_error[before], 0.5, rtol=1e-9)
    np.testing.assert_allclose(traces.attitude_error[after], 0.05, rtol=1e-9)
    hover = (square.total_mass * GRAVITY) ** 2 / 4
    thrust = 1.1 * square.total_mass * GRAVITY / 4
    step = np.zeros(SAMPLES)
    step[after] = (4 * thrust**2 - hover) / RATE
    for k in (500, 900):
        step[k] += (square.max_thrusts[k % 4] ** 2 - thrust**2) / RATE
    np.testing.assert_array_equal(traces.energy_above_hover[before], 0.0)
    np.testing.assert_allclose(traces.energy_above_hover, np.cumsum(step), rtol=1e-9)
    assert traces.energy_above_hover[TAKEOFF_SAMPLE] > 0.0


def test_a_flight_that_ends_before_the_take_off_window_is_refused(square):
    """Catches the empty-window check skipped or inverted, and the window's rounding tolerance
    lost: a take-off after the last sample is a FlightMetricsError (not a nan figure); the last
    sample itself is a one-sample window; a take-off time one rounding above a stamp keeps it.
    """
    flight = synthetic_flight(square)
    exact = flight_figures(flight, square, flight.times[TAKEOFF_SAMPLE])
    rounded = flight.times[TAKEOFF_SAMPLE] + 1e-13
    assert flight_figures(flight, square, rounded).energy == exact.energy
    energy = flight_traces(flight, square, rounded).energy_above_hover
    assert energy[TAKEOFF_SAMPLE] > 0.0 and energy[TAKEOFF_SAMPLE - 1] == 0.0
    # the tolerance's own end: a stamp exactly 1e-12 s before the take-off is in the window
    takeoff = 2.5
    flight.times[TAKEOFF_SAMPLE] = takeoff - 1e-12
    flight.times[TAKEOFF_SAMPLE + 1 :] += takeoff - flight.times[TAKEOFF_SAMPLE + 1]
    at_edge = flight_figures(flight, square, takeoff)
    assert at_edge.energy == exact.energy and at_edge.attitude_rms == exact.attitude_rms
    energy = flight_traces(flight, square, takeoff).energy_above_hover
    assert energy[TAKEOFF_SAMPLE] > 0.0 and energy[TAKEOFF_SAMPLE - 1] == 0.0
    with pytest.raises(FlightMetricsError, match="the flight ends before the take-off window"):
        flight_figures(flight, square, flight.times[-1] + 0.01)
    last = flight_figures(flight, square, flight.times[-1])
    assert last.attitude_rms == pytest.approx(0.05, rel=1e-9)
    assert last.energy.hover_sum == pytest.approx((square.total_mass * GRAVITY) ** 2 / 4)


def test_gravity_in_the_structure_frame_normalises_and_checks_its_input():
    """Catches the quaternion normalisation or the shape check of
    ``gravity_in_structure_frame`` lost: a quaternion scaled by 3 gives the same unit vector,
    (N, 3) and (4,) inputs are refused.
    """
    q = np.array([[1.0, 0.0, 0.0, 0.0], [3 * math.cos(0.2), 3 * math.sin(0.2), 0.0, 0.0]])
    up = gravity_in_structure_frame(q)
    np.testing.assert_allclose(up[0], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(up[1], [0.0, math.sin(0.4), math.cos(0.4)], atol=1e-12)
    for bad in (np.ones((2, 3)), np.ones(4), np.ones((2, 5))):
        with pytest.raises(FlightMetricsError, match="quaternions must be \\(N, 4\\)"):
            gravity_in_structure_frame(bad)


def test_hover_energy_checks_the_pseudo_inverse_shape():
    """Catches the ``pseudo_inverse`` shape check skipped or weakened (``and`` for ``or``): a
    (6, 3n) transpose and a 1-D array are refused.
    """
    pinv = MinNormAllocator(
        np.array([[0.2, 0.2, 0.0], [-0.2, 0.2, 0.0], [-0.2, -0.2, 0.0], [0.2, -0.2, 0.0]])
    ).pseudo_inverse
    level = np.array([[1.0, 0.0, 0.0, 0.0]])
    assert hover_energy_per_sample(pinv, 4.0, level)[0] == pytest.approx(4 * GRAVITY**2)
    for bad in (pinv.T, pinv.ravel(), pinv[:, :5]):
        with pytest.raises(FlightMetricsError, match="pseudo_inverse must be \\(3n, 6\\)"):
            hover_energy_per_sample(bad, 4.0, level)


def test_energy_split_checks_shapes_and_rate():
    """Catches each of the energy split's checks skipped or weakened: 1-D thrusts, a hover
    array of another length, no samples, and a rate that is 0, negative, nan or inf.
    """
    thrusts = np.ones((3, 2))
    hover = np.ones(3)
    split = energy_split(thrusts, hover, 1e-3)  # a small positive rate is a rate
    assert split == EnergySplit(1e-3, 6.0, 3.0, 3.0)
    for bad_thrusts, bad_hover in (
        (np.ones(3), hover),
        (thrusts, np.ones(2)),
        (thrusts, np.ones((3, 1))),
        (np.ones((0, 2)), np.ones(0)),
    ):
        with pytest.raises(FlightMetricsError, match="must match"):
            energy_split(bad_thrusts, bad_hover, 100.0)
    for rate in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(FlightMetricsError, match="sample_rate must be > 0 Hz"):
            energy_split(thrusts, hover, rate)


def test_rms_window_and_checks():
    """Catches the RMS window's tolerance lost or reversed (a sample at exactly ``start`` -- or
    one rounding below it -- left out), the empty-window check skipped, and mismatched shapes
    accepted.
    """
    times = np.array([0.0, 0.1, 0.2, 0.3])
    errors = np.array([4.0, 3.0, 2.0, 1.0])
    assert rms(errors, times, start=0.2) == pytest.approx(math.sqrt(2.5))
    assert rms(errors, times, start=0.3) == pytest.approx(1.0)  # the sample at the start
    assert rms(errors, times, start=0.1 + 0.2) == pytest.approx(1.0)  # 0.30000000000000004
    edge = times.copy()
    edge[3] = 0.4 - 1e-12  # exactly the tolerance before the start: still in the window
    assert rms(errors, edge, start=0.4) == pytest.approx(1.0)
    with pytest.raises(FlightMetricsError, match="no sample at or after t = 0.5 s"):
        rms(errors, times, start=0.5)
    for bad_errors, bad_times in (
        (errors, times[:3]),
        (np.ones((4, 3, 1)), times),
        (np.ones((3, 2)), times),
    ):
        with pytest.raises(FlightMetricsError, match="must match"):
            rms(bad_errors, bad_times)


def test_saturation_counts_thrusts_at_the_max_not_just_below():
    """Catches the saturation test moved (``>`` for ``>=``, or a looser fraction): a thrust at
    the max thrust, or within its 1e-9 relative tolerance, counts; 1e-6 below does not.
    """
    max_thrusts = np.array([50.0, 60.0])
    thrusts = np.array(
        [[50.0, 0.0], [0.0, 60.0 * (1 - 5e-10)], [50.0 * (1 - 1e-6), 59.99994], [0.0, 0.0]]
    )
    assert saturated_samples(thrusts, max_thrusts) == 2
    at_tolerance = SATURATION_FRACTION * max_thrusts  # the tolerance's own end counts
    assert saturated_samples(np.array([[at_tolerance[0], 0.0], [0.0, 0.0]]), max_thrusts) == 1


def test_figures_are_frozen_values():
    """Catches ``frozen=True`` dropped from the figures' dataclasses: a study's row cannot be
    changed after it is measured.
    """
    split = EnergySplit(100.0, 1.0, 0.5, 0.5)
    with pytest.raises(AttributeError):
        split.total_sum = 2.0  # type: ignore[misc]
    figures = FlightFigures(split, 0.1, 0.1, 0.01, 0, 2.0)
    with pytest.raises(AttributeError):
        figures.attitude_rms = 0.0  # type: ignore[misc]
    # a row without the supervision figures: no lift-off known, nothing over the limit, the
    # governor never slowed the reference
    assert (figures.lift_off_time, figures.over_limit_samples, figures.governor_min_scale) == (
        None,
        0,
        1.0,
    )


def test_traces_are_frozen_and_compared_by_identity(square):
    """Catches ``frozen`` or ``eq=False`` dropped from FlightTraces (array fields: a generated
    ``==`` would compare arrays and raise on their truth value).
    """
    flight = synthetic_flight(square)
    first = flight_traces(flight, square, 2.0)
    second = flight_traces(flight, square, 2.0)
    assert first != second and first == first
    with pytest.raises(AttributeError):
        first.times = np.zeros(1)  # type: ignore[misc]
