"""Gain modes (scaled | fixed) and feed-forward models (true | nominal | none)."""

import numpy as np
import pytest

from modquad_ctrl.controller import compute_wrench, ControlParams, Gains, GainsError
from modquad_ctrl.runner import NO_NOISE, run, RunConfig
from modquad_ctrl.trajectories import Hover, SixDof
from modquad_opt.inventory import load_inventory
from modquad_opt.structure import FlightStructure
from modquad_sim.dynamics import make_state

PLUS = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])


@pytest.fixture(scope="module")
def plus():
    return FlightStructure(load_inventory("five_equal"), PLUS, 0.4)


def _off_reference(t: float = 1.3):
    ref = SixDof().sample(t)
    state = make_state(
        ref.position + [0.05, -0.02, 0.03],
        ref.velocity + [0.1, 0, 0],
        ref.quaternion,
        ref.angular_velocity + [0.05, 0.1, 0],
    )
    return ref, state


def test_fixed_gains_with_the_true_model_equal_scaled(plus):
    ref, state = _off_reference()
    params = ControlParams.from_structure(plus)
    moments = np.diag(plus.inertia)
    assert np.allclose(plus.inertia, np.diag(moments))  # the plus is symmetric: J_S diagonal
    fixed = Gains(gain_mode="fixed", nominal_mass=plus.total_mass, nominal_inertia=tuple(moments))
    np.testing.assert_allclose(
        compute_wrench(state, ref, params, fixed),
        compute_wrench(state, ref, params, Gains()),
        atol=1e-12,
    )


def test_fixed_gains_do_not_depend_on_the_structure(plus):
    """Feedback of the fixed mode is the same for a structure of twice the mass and inertia."""
    ref, state = _off_reference()
    params = ControlParams.from_structure(plus)
    heavy = ControlParams(
        2 * params.mass, 2 * params.inertia, params.allocator, params.max_thrusts
    )
    gains = Gains(
        gain_mode="fixed",
        nominal_mass=3.0,
        nominal_inertia=(0.2, 0.2, 0.4),
        feedforward_model="nominal",
    )
    np.testing.assert_allclose(
        compute_wrench(state, ref, params, gains),
        compute_wrench(state, ref, heavy, gains),
        atol=1e-12,
    )
    scaled = Gains()
    assert not np.allclose(
        compute_wrench(state, ref, params, scaled), compute_wrench(state, ref, heavy, scaled)
    )


def test_feedforward_none_drops_the_dynamic_terms(plus):
    ref = SixDof().sample(1.3)
    on_reference = make_state(ref.position, ref.velocity, ref.quaternion, ref.angular_velocity)
    params = ControlParams.from_structure(plus)
    wrench = compute_wrench(on_reference, ref, params, Gains(feedforward_model="none"))
    # no error, no feed-forward: only the weight (with the true mass), no torque
    np.testing.assert_allclose(
        ref.rotation @ wrench[:3], [0, 0, plus.total_mass * 9.81], atol=1e-9
    )
    np.testing.assert_allclose(wrench[3:], 0.0, atol=1e-12)
    nominal = compute_wrench(
        on_reference, ref, params, Gains(feedforward_model="nominal", nominal_mass=1.0)
    )
    np.testing.assert_allclose(
        ref.rotation @ nominal[:3], 1.0 * (ref.acceleration + [0, 0, 9.81]), atol=1e-9
    )


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"gain_mode": "adaptive"}, "gain_mode"),
        ({"feedforward_model": "exact"}, "feedforward_model"),
        ({"nominal_mass": 0.0}, "nominal_mass"),
        ({"nominal_inertia": (1.0, -1.0, 1.0)}, "nominal_inertia"),
        ({"nominal_inertia": (1.0, 1.0)}, "nominal_inertia"),
    ],
)
def test_bad_gain_model_is_rejected(kwargs, match):
    with pytest.raises(GainsError, match=match):
        Gains(**kwargs)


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
    ref, _ = _off_reference()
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
    gains = Gains(gain_mode="fixed", nominal_mass=nominal_mass, feedforward_model="nominal")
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
