"""Closed loop through the ROS-free runner (modquad_sim physics + controller at 100 Hz)."""

import math

import numpy as np
import pytest

from modquad_bringup.runner import NO_NOISE, run, RunConfig, RunSettingsError
from modquad_common.body_state import make_state
from modquad_common.inventory import load_inventory
from modquad_common.structure import FlightStructure
from modquad_ctrl.controller import compute_wrench, ControlParams, Gains, GainsError
from modquad_ctrl.trajectories import Circle, euler_quaternion, Hover, SixDof
from modquad_opt.model.fitness import structure_fitness

PLUS = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])
ELL = np.array([[0, 0], [1, 0], [2, 0], [3, 0], [0, 1]])


@pytest.fixture(scope="module")
def plus():
    return FlightStructure(load_inventory("five_equal"), PLUS, 0.4)


@pytest.fixture(scope="module")
def ell():
    return FlightStructure(load_inventory("five_equal"), ELL, 0.4)


def test_wrench_at_the_reference_is_the_feed_forward(plus):
    """On the reference (no error), the wrench is exactly M (a_ref + g z) and J w' + w x J w."""
    traj = SixDof()
    ref = traj.sample(1.3)
    state = make_state(ref.position, ref.velocity, ref.quaternion, ref.angular_velocity)
    params = ControlParams.from_structure(plus)
    wrench = compute_wrench(state, ref, params, Gains())
    force_world = plus.total_mass * (ref.acceleration + [0, 0, 9.81])
    np.testing.assert_allclose(ref.rotation @ wrench[:3], force_world, atol=1e-9)
    w = ref.angular_velocity
    j = plus.inertia
    np.testing.assert_allclose(
        wrench[3:], j @ ref.angular_acceleration + np.cross(w, j @ w), atol=1e-9
    )


def test_attitude_error_torque_restores(plus):
    """A small roll error gives a restoring torque -wa^2 J_S e_R about x."""
    ref = Hover((0, 0, 1)).sample(0.0)
    state = make_state((0, 0, 1), quaternion=euler_quaternion(0.01, 0.0, 0.0))
    wrench = compute_wrench(state, ref, ControlParams.from_structure(plus), Gains())
    expected = -(6.0**2) * plus.inertia @ np.array([math.sin(0.01), 0, 0])
    np.testing.assert_allclose(wrench[3:], expected, rtol=1e-3, atol=1e-9)


def test_hover_holds_within_millimetres(plus):
    result = run(
        plus,
        Hover((0.0, 0.0, 1.0)),
        RunConfig(duration=10.0, noise=NO_NOISE),
        np.random.default_rng(0),
    )
    assert result.tracking.position_max < 1e-3
    assert result.tracking.attitude_max < 1e-3
    assert result.commands[-1, :, 2].sum() == pytest.approx(plus.total_mass * 9.81, rel=1e-6)


def test_hover_with_noise_is_deterministic_and_bounded(plus):
    config = RunConfig(duration=3.0)
    a = run(plus, Hover(), config, np.random.default_rng(7))
    b = run(plus, Hover(), config, np.random.default_rng(7))
    np.testing.assert_array_equal(a.states, b.states)
    assert a.tracking.position_rms < 0.01  # noise std 5 mm position / 20 mm/s velocity


def test_position_step_converges(plus):
    # PD (integral_ratio 0): the step settles with the position loop's poles
    pd = Gains(integral_ratio=0.0)
    config = RunConfig(duration=6.0, noise=NO_NOISE, initial_offset=(0.5, -0.5, 0.3), gains=pd)
    result = run(plus, Hover((0.0, 0.0, 1.0)), config, np.random.default_rng(0))
    error = np.linalg.norm(result.states[:, 0:3] - [0.0, 0.0, 1.0], axis=1)
    assert error[0] == pytest.approx(math.sqrt(0.59))
    assert error[-1] < 2e-3
    assert error[400:].max() < 0.01  # settled after 4 s
    # over-actuated: the lateral step needs no tilt of the structure
    assert result.tracking.attitude_max < 0.01


def test_position_step_converges_with_the_default_integral_action(plus):
    """The default PID (integral_ratio 4/27: poles -wp/3 (double) and -4 wp/3): the integral of
    the step's error makes it overshoot once and settle with the slow pair, exp(-wp t / 3) --
    the price of rejecting steady disturbances (a step of the reference in flight is a transient
    the integral also sees; the take-off climb avoids one at the start).
    """
    config = RunConfig(duration=15.0, noise=NO_NOISE, initial_offset=(0.5, -0.5, 0.3))
    result = run(plus, Hover((0.0, 0.0, 1.0)), config, np.random.default_rng(0))
    error = np.linalg.norm(result.states[:, 0:3] - [0.0, 0.0, 1.0], axis=1)
    assert error[-1] < 2e-3
    assert error.max() <= error[0] + 1e-9  # no overshoot beyond the initial offset


def test_takeoff_from_the_ground(plus):
    config = RunConfig(duration=8.0, noise=NO_NOISE, start="ground", metrics_start=5.0)
    result = run(plus, Hover((0.0, 0.0, 1.0)), config, np.random.default_rng(0))
    assert result.tracking.position_max < 0.01


def test_circle_is_tracked(plus):
    result = run(
        plus,
        Circle(radius=1.0, period=10.0, height=1.0),
        RunConfig(duration=10.0, noise=NO_NOISE),
        np.random.default_rng(0),
    )
    assert result.tracking.position_rms < 0.01  # 0.63 m/s around a 1 m circle
    assert result.tracking.attitude_rms < 1e-3


def test_six_dof_tracks_attitude_independently_of_position(plus):
    result = run(
        plus, SixDof(), RunConfig(duration=12.0, noise=NO_NOISE), np.random.default_rng(0)
    )
    reference_tilt = np.degrees(
        np.arccos(
            np.clip(
                1
                - 2
                * (
                    result.reference_quaternions[:, 1] ** 2
                    + result.reference_quaternions[:, 2] ** 2
                ),
                -1,
                1,
            )
        )
    )
    assert reference_tilt.max() > 3.0  # the reference does tilt by degrees ...
    assert result.tracking.attitude_rms < math.radians(0.1)  # ... and it is followed to < 0.1 deg
    assert result.tracking.position_rms < 0.05


def test_figure_eight_flies_level(plus):
    """Translation without any tilt of the structure: a quadrotor would have to tilt by
    atan(a / g) to accelerate sideways; the over-actuated plus tilts its modules instead.
    """
    level = SixDof(roll_amplitude=0.0, pitch_amplitude=0.0, yaw_amplitude=0.0)
    result = run(plus, level, RunConfig(duration=12.0, noise=NO_NOISE), np.random.default_rng(0))
    lateral = max(np.linalg.norm(level.sample(t).acceleration[:2]) for t in result.times)
    assert math.degrees(math.atan(lateral / 9.81)) > 1.0  # a quadrotor would tilt by > 1 deg
    q = result.states[:, 6:10]
    tilt = np.degrees(np.arccos(np.clip(1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2), -1, 1)))
    assert tilt.max() < 0.05
    assert result.tracking.position_rms < 0.05


def test_fitter_structure_needs_less_thrust_energy(plus, ell):
    """Plus (higher fitness) vs L of five equal modules on the 6-DoF trajectory.

    Measured: the plus needs less thrust energy above hover (the torque share of the minimum-norm
    forces is smaller for the better-conditioned layout); the attitude error is NOT smaller --
    the gains are scaled by J_S, so both have the same attitude dynamics (see the report).
    """
    assert structure_fitness(plus).fitness > structure_fitness(ell).fitness
    config = RunConfig(duration=12.0, noise=NO_NOISE)
    excess = {}
    for name, structure in (("plus", plus), ("ell", ell)):
        result = run(structure, SixDof(), config, np.random.default_rng(0))
        hover = np.sum((structure.masses * 9.81) ** 2) * result.stamps.size
        excess[name] = result.thrust.energy_index - hover
    assert 0 < excess["plus"] < excess["ell"]


def test_bad_settings_raise():
    with pytest.raises(RunSettingsError, match="multiple"):
        RunConfig(control_rate=300.0, physics_rate=1000.0)
    with pytest.raises(RunSettingsError, match="start"):
        RunConfig(start="air")
    with pytest.raises(GainsError, match="integral_ratio"):
        Gains(integral_ratio=2.5)
