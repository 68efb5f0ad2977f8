"""Reference trajectories: analytic derivatives against finite differences, unit quaternions."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from modquad_common.geometry import quaternion_to_rotation
from modquad_ctrl.trajectories import (
    Circle,
    euler_quaternion,
    Hover,
    make_trajectory,
    SixDof,
    TrajectoryError,
)

TRAJECTORIES = [Hover((0.5, -1.0, 2.0), 0.3), Circle(1.5, 7.0, 1.2, (0.3, -0.2), 0.4), SixDof()]
H = 1e-5


def _rotation_rate(traj, t):
    """Body angular velocity from R^T dR/dt by central differences."""
    r0 = traj.sample(t).rotation
    dr = (traj.sample(t + H).rotation - traj.sample(t - H).rotation) / (2 * H)
    w_hat = r0.T @ dr
    return np.array([w_hat[2, 1], w_hat[0, 2], w_hat[1, 0]])


@pytest.mark.parametrize("traj", TRAJECTORIES, ids=lambda t: type(t).__name__)
@pytest.mark.parametrize("t", [0.0, 0.37, 2.9, 11.4])
def test_derivatives_match_finite_differences(traj, t):
    ref = traj.sample(t)
    plus, minus = traj.sample(t + H), traj.sample(t - H)
    np.testing.assert_allclose((plus.position - minus.position) / (2 * H), ref.velocity, atol=1e-7)
    np.testing.assert_allclose(
        (plus.velocity - minus.velocity) / (2 * H), ref.acceleration, atol=1e-7
    )
    np.testing.assert_allclose(_rotation_rate(traj, t), ref.angular_velocity, atol=1e-7)
    np.testing.assert_allclose(
        (plus.angular_velocity - minus.angular_velocity) / (2 * H),
        ref.angular_acceleration,
        atol=1e-7,
    )
    assert np.linalg.norm(ref.quaternion) == pytest.approx(1.0)


@settings(max_examples=50, deadline=None)
@given(st.floats(-1.4, 1.4), st.floats(-1.4, 1.4), st.floats(-3.1, 3.1))
def test_euler_quaternion_is_zyx(roll, pitch, yaw):
    def rx(a):
        return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])

    def ry(a):
        return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])

    def rz(a):
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])

    np.testing.assert_allclose(
        quaternion_to_rotation(euler_quaternion(roll, pitch, yaw)),
        rz(yaw) @ ry(pitch) @ rx(roll),
        atol=1e-12,
    )


def test_circle_geometry():
    circle = Circle(radius=2.0, period=8.0, height=1.5, center=(1.0, -1.0))
    for t in np.linspace(0, 8, 17):
        ref = circle.sample(t)
        assert np.hypot(ref.position[0] - 1.0, ref.position[1] + 1.0) == pytest.approx(2.0)
        assert ref.position[2] == pytest.approx(1.5)
        assert np.linalg.norm(ref.velocity) == pytest.approx(2.0 * 2 * math.pi / 8.0)
        assert np.linalg.norm(ref.acceleration) == pytest.approx(2.0 * (2 * math.pi / 8.0) ** 2)
    np.testing.assert_allclose(circle.sample(0.0).position, [3.0, -1.0, 1.5])


def test_six_dof_moves_attitude_independently():
    traj = SixDof()
    tilts = [np.degrees(np.arccos(traj.sample(t).rotation[2, 2])) for t in np.linspace(0, 20, 201)]
    assert 3.0 < max(tilts) < 10.0  # a few degrees of roll/pitch
    np.testing.assert_allclose(traj.sample(0.0).position, traj.center)


def test_bad_parameters_raise():
    with pytest.raises(TrajectoryError, match="period"):
        Circle(period=0.0)
    with pytest.raises(TrajectoryError, match="finite"):
        Hover((0.0, float("nan"), 1.0))
    with pytest.raises(TrajectoryError, match="3 numbers"):
        Hover((0.0, 1.0))
    with pytest.raises(TrajectoryError, match="unknown trajectory"):
        make_trajectory("loop")
