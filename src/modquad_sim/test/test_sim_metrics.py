"""Tracking metrics against closed forms: constant offsets, known rotations, thrust sums by hand,
and the zero-order-hold time alignment.
"""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from modquad_sim.metrics import (
    align_hold,
    MetricsError,
    quaternion_angle,
    thrust_metrics,
    time_base,
    tracking_errors,
    tracking_metrics,
)

MS = 1_000_000  # ns


def axis_angle_xyzw(axis, angle):
    """Quaternion (x, y, z, w) of a rotation by ``angle`` rad about ``axis``."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([math.sin(angle / 2) * axis, [math.cos(angle / 2)]])


def test_time_base_of_uniform_stamps():
    t = np.arange(0, 101) * 10 * MS  # 100 Hz for 1 s
    base = time_base(t)
    assert base.samples == 101
    assert base.duration == pytest.approx(1.0)
    assert base.sample_rate == pytest.approx(100.0)
    assert time_base(np.array([5])).sample_rate == 0.0


def test_constant_offset_gives_rms_equal_to_offset():
    t = np.arange(50) * 10 * MS
    ref = np.column_stack([np.sin(t * 1e-9), np.cos(t * 1e-9), np.full(t.size, 2.0)])
    offset = np.array([0.03, -0.04, 0.0])  # |offset| = 0.05 m
    q = np.tile([0.0, 0.0, 0.0, 1.0], (t.size, 1))
    m = tracking_metrics(t, ref + offset, q, t, ref, q)
    assert m.position_rms == pytest.approx(0.05, rel=1e-12)
    assert m.position_max == pytest.approx(0.05, rel=1e-12)
    assert m.attitude_rms == pytest.approx(0.0, abs=1e-12)
    assert m.unmatched == 0
    assert m.time.sample_rate == pytest.approx(100.0)


def test_rms_of_two_levels():
    # half the samples off by 0.1 m, half by 0.3 m: RMS = sqrt((0.01 + 0.09) / 2)
    t = np.arange(10) * MS
    p_ref = np.zeros((10, 3))
    p = np.zeros((10, 3))
    p[:5, 0], p[5:, 2] = 0.1, -0.3
    q = np.tile([1.0, 0.0, 0.0, 0.0], (10, 1))
    m = tracking_metrics(t, p, q, t, p_ref, q)
    assert m.position_rms == pytest.approx(math.sqrt(0.05), rel=1e-12)
    assert m.position_max == pytest.approx(0.3, rel=1e-12)


@pytest.mark.parametrize("angle", [1e-7, 0.01, 0.5, 2.0, math.pi - 1e-6])
@pytest.mark.parametrize("axis", [(1, 0, 0), (0, 0, 1), (1, -2, 0.5)])
def test_known_rotation_angle(axis, angle):
    base = axis_angle_xyzw((0.3, 0.2, 1.0), 0.7)
    delta = axis_angle_xyzw(axis, angle)
    # q = delta (x) base in (x, y, z, w): the rotation between q and base is `angle`
    x1, y1, z1, w1 = delta
    x2, y2, z2, w2 = base
    q = np.array(
        [
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        ]
    )
    assert quaternion_angle(q, base) == pytest.approx(angle, rel=1e-6, abs=1e-12)
    assert quaternion_angle(-q, base) == pytest.approx(angle, rel=1e-6, abs=1e-12)  # double cover
    assert quaternion_angle(3.0 * q, base) == pytest.approx(
        angle, rel=1e-6, abs=1e-12
    )  # not normalised


def test_component_order_does_not_matter():
    a = axis_angle_xyzw((1, 2, 3), 0.4)
    b = axis_angle_xyzw((-1, 0, 2), 1.1)
    wxyz = [3, 0, 1, 2]
    assert quaternion_angle(a[wxyz], b[wxyz]) == pytest.approx(quaternion_angle(a, b), rel=1e-14)


def test_attitude_rms_of_constant_yaw_error():
    t = np.arange(20) * 10 * MS
    ref = np.tile(axis_angle_xyzw((0, 0, 1), 0.2), (20, 1))
    q = np.tile(axis_angle_xyzw((0, 0, 1), 0.2 + 0.15), (20, 1))
    p = np.zeros((20, 3))
    m = tracking_metrics(t, p, q, t, p, ref)
    assert m.attitude_rms == pytest.approx(0.15, rel=1e-10)
    assert m.attitude_max == pytest.approx(0.15, rel=1e-10)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=1, max_size=30))
def test_attitude_rms_matches_independent_sum(angles):
    # rotations about one axis: the angle between R(a) and R(0) is |a| (|a| <= pi)
    q = np.array([axis_angle_xyzw((0, 1, 0), a) for a in angles])
    ref = np.tile([0.0, 0.0, 0.0, 1.0], (len(angles), 1))
    t = np.arange(len(angles)) * MS
    m = tracking_metrics(t, np.zeros((len(angles), 3)), q, t, np.zeros((len(angles), 3)), ref)
    assert m.attitude_rms == pytest.approx(
        math.sqrt(sum(a * a for a in angles) / len(angles)), rel=1e-9, abs=1e-9
    )


def test_thrust_energy_by_hand():
    t = np.array([0, 10, 20]) * MS
    thrust = np.array([[1.0, 2.0], [3.0, 4.0], [0.0, 6.0]])
    m = thrust_metrics(t, thrust, max_thrusts=[5.0, 6.0])
    assert m.energy_index == pytest.approx(1 + 4 + 9 + 16 + 0 + 36)
    assert m.mean_squared_thrust == pytest.approx(66 / 3)
    assert m.max_fraction == pytest.approx(1.0)  # 6 N of 6 N
    assert m.saturated_samples == 1
    assert m.time.duration == pytest.approx(0.02)
    assert m.time.sample_rate == pytest.approx(100.0)
    no_limits = thrust_metrics(t, thrust)
    assert math.isnan(no_limits.max_fraction) and no_limits.saturated_samples == 0
    assert no_limits.energy_index == m.energy_index


def test_hold_alignment_uses_latest_reference_not_after_the_state():
    ref_t = np.array([0, 100, 200]) * MS
    state_t = np.array([-50, 0, 50, 99, 100, 150, 250, 400]) * MS
    index = align_hold(state_t, ref_t)
    assert index.tolist() == [-1, 0, 0, 0, 1, 1, 2, 2]
    aged = align_hold(state_t, ref_t, max_age=0.06)  # 60 ms
    assert aged.tolist() == [-1, 0, 0, -1, 1, 1, 2, -1]


def test_alignment_picks_the_setpoint_current_at_each_state():
    # setpoints step 0 -> 1 m at t = 1 s; state constant at 1 m sampled every 0.25 s from 0.5 s
    ref_t = np.array([0, 1000]) * MS
    ref_p = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    state_t = np.array([500, 750, 1000, 1250]) * MS
    state_p = np.tile([1.0, 0.0, 0.0], (4, 1))
    q = np.tile([0.0, 0.0, 0.0, 1.0], (4, 1))
    matched, pos_err, _ = tracking_errors(state_t, state_p, q, ref_t, ref_p, q[:2])
    assert matched.tolist() == [0, 1, 2, 3]
    assert pos_err.tolist() == [1.0, 1.0, 0.0, 0.0]
    m = tracking_metrics(state_t, state_p, q, ref_t, ref_p, q[:2])
    assert m.position_rms == pytest.approx(math.sqrt(0.5))


def test_state_before_the_first_reference_is_left_out():
    ref_t = np.array([100, 200]) * MS
    state_t = np.array([0, 50, 100, 200]) * MS
    q = np.tile([0.0, 0.0, 0.0, 1.0], (4, 1))
    p = np.array([[9.0, 0, 0], [9.0, 0, 0], [0.1, 0, 0], [0.1, 0, 0]])
    m = tracking_metrics(state_t, p, q, ref_t, np.zeros((2, 3)), q[:2])
    assert m.unmatched == 2
    assert m.position_rms == pytest.approx(0.1)
    assert m.time.samples == 2 and m.time.duration == pytest.approx(0.1)


def test_errors_are_named():
    q = np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
    with pytest.raises(MetricsError, match="sorted"):
        tracking_metrics(
            np.array([10, 0]), np.zeros((2, 3)), q, np.array([0, 1]), np.zeros((2, 3)), q
        )
    with pytest.raises(MetricsError, match="shape"):
        tracking_metrics(
            np.array([0, 1]), np.zeros((3, 3)), q, np.array([0, 1]), np.zeros((2, 3)), q
        )
    with pytest.raises(MetricsError, match="NaN"):
        tracking_metrics(
            np.array([0, 1]), np.full((2, 3), np.nan), q, np.array([0, 1]), np.zeros((2, 3)), q
        )
    with pytest.raises(MetricsError, match="integer"):
        time_base(np.array([0.0, 1.0]))
    with pytest.raises(MetricsError, match="no state sample"):
        tracking_metrics(
            np.array([0, 1]), np.zeros((2, 3)), q, np.array([5, 6]), np.zeros((2, 3)), q
        )
    with pytest.raises(MetricsError, match="non-zero"):
        quaternion_angle([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
    with pytest.raises(MetricsError, match="max_thrusts"):
        thrust_metrics(np.array([0]), np.ones((1, 2)), [1.0, 0.0])
    with pytest.raises(MetricsError, match="non-empty"):
        time_base(np.array([], dtype=np.int64))
