"""Gain modes (scaled | fixed) and feed-forward models (true | nominal | none) of the controller
core; the flights with each are in modquad_bringup's test_bringup_gain_modes.py.
"""

import numpy as np
import pytest

from modquad_common.body_state import make_state
from modquad_common.inventory import load_inventory
from modquad_common.structure import FlightStructure
from modquad_ctrl.controller import compute_wrench, ControlParams, Gains, GainsError
from modquad_ctrl.trajectories import SixDof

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
