"""Flights with each gain mode (scaled | fixed) and feed-forward model (true | nominal | none) in
the ROS-free closed loop (the controller core's own checks are in modquad_ctrl's
test_ctrl_gain_modes.py).
"""

import numpy as np
import pytest

from modquad_bringup.runner import NO_NOISE, run, RunConfig
from modquad_common.body_state import make_state
from modquad_common.inventory import load_inventory
from modquad_common.structure import FlightStructure
from modquad_ctrl.controller import compute_wrench, ControlParams, Gains
from modquad_ctrl.trajectories import Hover, SixDof

PLUS = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])


@pytest.fixture(scope="module")
def plus():
    return FlightStructure(load_inventory("five_equal"), PLUS, 0.4)


def test_runner_flies_every_mode(plus):
    """Each combination tracks six_dof; with a wrong nominal model the error is larger."""
    rms = {}
    for mode, model in (("scaled", "true"), ("fixed", "nominal"), ("fixed", "none")):
        gains = Gains(
            gain_mode=mode,
            nominal_mass=0.5 * plus.total_mass,
            nominal_inertia=(0.1, 0.1, 0.2),
            feedforward_model=model,
        )
        result = run(
            plus,
            SixDof(),
            RunConfig(duration=3.0, noise=NO_NOISE, gains=gains),
            np.random.default_rng(0),
        )
        rms[(mode, model)] = result.tracking.position_rms
        assert np.all(np.isfinite(result.commands))
    assert rms[("scaled", "true")] < rms[("fixed", "nominal")]
    assert rms[("scaled", "true")] < 0.05


def _hover_height_error(structure, gains, duration=8.0):
    """Reference minus true height, m, at the end of a noise-free hover (settled)."""
    result = run(
        structure,
        Hover(),
        RunConfig(duration=duration, noise=NO_NOISE, gains=gains),
        np.random.default_rng(0),
    )
    return result.reference_positions[-1] - result.states[-1, 0:3]


def test_fixed_gains_without_feedforward_still_hover_on_the_true_weight(plus):
    """Regression: ``none`` compensated M_nom g (not M g), so fixed + none sank ~1 m."""
    gains = Gains(gain_mode="fixed", nominal_mass=1.0, feedforward_model="none")
    error = _hover_height_error(plus, gains)
    np.testing.assert_allclose(error, 0.0, atol=1e-3)
    params = ControlParams.from_structure(plus)
    params_heavy = ControlParams(
        2 * params.mass, params.inertia, params.allocator, params.max_thrusts
    )
    ref = SixDof().sample(1.3)  # the pose of the controller tests' off-reference state
    on_ref = make_state(ref.position, ref.velocity, ref.quaternion, ref.angular_velocity)
    weight = [0, 0, 2 * params.mass * params.gravity]
    np.testing.assert_allclose(
        ref.rotation @ compute_wrench(on_ref, ref, params_heavy, gains)[:3], weight, atol=1e-9
    )


@pytest.mark.parametrize("mass_ratio", [0.9, 1.2])
def test_a_wrong_nominal_mass_sags_by_the_weight_error_over_kp(plus, mass_ratio):
    """``nominal`` trims M_nom g: without integral action the hover settles (M - M_nom) g / K_p
    below the reference, K_p = M_nom wp^2 of the fixed gains.
    """
    params = ControlParams.from_structure(plus)
    nominal_mass = mass_ratio * params.mass
    # PD (the default integral action, issue 15, would trim the sag away)
    gains = Gains(
        gain_mode="fixed",
        nominal_mass=nominal_mass,
        feedforward_model="nominal",
        integral_ratio=0.0,
    )
    assert gains.integral_ratio == 0.0
    sag = (
        (params.mass - nominal_mass)
        * params.gravity
        / (nominal_mass * gains.position_frequency**2)
    )
    error = _hover_height_error(plus, gains)
    assert abs(sag) > 0.1
    assert error[2] == pytest.approx(sag, rel=1e-3)
    np.testing.assert_allclose(error[:2], 0.0, atol=1e-6)
