"""Reference scaling and the reference governor (modquad_ctrl.governor, Controller.step)."""

import math

import numpy as np
import pytest

from modquad_common.body_state import make_state
from modquad_common.geometry import quaternion_multiply, quaternion_to_rotation
from modquad_common.inventory import load_inventory
from modquad_common.structure import FlightStructure
from modquad_ctrl.controller import Controller, ControlParams
from modquad_ctrl.fault_tolerant import FaultStatus
from modquad_ctrl.governor import (
    GovernorError,
    ReferenceGovernor,
    right_jacobian,
    right_jacobian_inverse,
    rotation_exp,
    rotation_log,
    scaled_reference,
)
from modquad_ctrl.trajectories import euler_quaternion, Hover, make_trajectory

#: The study's aggressive 6-DoF reference (regimes b-d): 20/20/40 deg at 2/2.5/3 s.
AGGRESSIVE = make_trajectory(
    "six_dof", 1.0, tuple(math.radians(a) for a in (20.0, 20.0, 40.0)), (2.0, 2.5, 3.0)
)


def test_exp_log_and_jacobians_are_inverses():
    rng = np.random.default_rng(0)
    for _ in range(20):
        phi = rng.normal(size=3) * 0.8
        np.testing.assert_allclose(rotation_log(rotation_exp(phi)), phi, atol=1e-12)
        np.testing.assert_allclose(
            right_jacobian(phi) @ right_jacobian_inverse(phi), np.eye(3), atol=1e-12
        )
    np.testing.assert_allclose(rotation_log(np.array([1.0, 0, 0, 0])), 0.0)


def test_right_jacobian_maps_the_rotation_vector_rate_to_body_rates():
    rng = np.random.default_rng(1)
    phi, rate = rng.normal(size=3) * 0.6, rng.normal(size=3)
    h = 1e-6
    r0, r1 = (quaternion_to_rotation(rotation_exp(phi + t * rate)) for t in (0.0, h))
    numeric = (r0.T @ (r1 - r0)) / h  # [w]x
    body = np.array([numeric[2, 1], numeric[0, 2], numeric[1, 0]])
    np.testing.assert_allclose(body, right_jacobian(phi) @ rate, atol=1e-5)


def test_scaled_reference_ends_and_its_rates():
    """A scale of 1 is the reference, 0 the base (level, no feed-forward), and in between the body
    rates are those of the curve R_b Exp(s phi(t)) (numeric derivative).
    """
    base = euler_quaternion(0.0, 0.0, 0.2)
    t = 0.7
    reference = AGGRESSIVE.sample(t)
    assert scaled_reference(reference, base, 1.0) is reference
    zero = scaled_reference(reference, base, 0.0)
    np.testing.assert_allclose(zero.quaternion, base)
    for vector in (zero.acceleration, zero.angular_velocity, zero.angular_acceleration):
        np.testing.assert_array_equal(vector, 0.0)
    np.testing.assert_array_equal(zero.position, reference.position)
    np.testing.assert_array_equal(zero.velocity, reference.velocity)
    s, h = 0.4, 1e-6
    a = scaled_reference(AGGRESSIVE.sample(t), base, s)
    b = scaled_reference(AGGRESSIVE.sample(t + h), base, s)
    r0, r1 = quaternion_to_rotation(a.quaternion), quaternion_to_rotation(b.quaternion)
    numeric = (r0.T @ (r1 - r0)) / h
    body = np.array([numeric[2, 1], numeric[0, 2], numeric[1, 0]])
    np.testing.assert_allclose(body, a.angular_velocity, atol=1e-4)
    np.testing.assert_allclose(a.acceleration, s * reference.acceleration)
    # the attitude is on the geodesic: the angle from the base is s times the reference's
    relative = quaternion_multiply(base * [1, -1, -1, -1], reference.quaternion)
    scaled_relative = quaternion_multiply(base * [1, -1, -1, -1], a.quaternion)
    angle = np.linalg.norm(rotation_log(relative))
    assert np.linalg.norm(rotation_log(scaled_relative)) == pytest.approx(s * angle)


def test_governor_memory():
    with pytest.raises(GovernorError):
        ReferenceGovernor(rate=0.0)
    governor = ReferenceGovernor(rate=1.0)
    governor.advance(0.0, 0.1)  # even the feedback was out of reach: the attitude shrinks
    assert governor.factor == pytest.approx(0.9)
    governor.advance(0.5, 0.1)  # the feed-forward cut in part: held
    assert governor.factor == pytest.approx(0.9)
    governor.advance(1.0, 0.5)  # reachable: back up, at most 1
    assert governor.factor == 1.0


def _weak_case1(scale: float) -> FlightStructure:
    modules = load_inventory("case1")
    from dataclasses import replace

    weak = tuple(replace(m, max_thrust=m.max_thrust * scale) for m in modules)
    cells = np.array([(k % 6, k // 6) for k in range(30)])
    return FlightStructure(weak, cells, 0.4)


def _on_reference(reference):
    """The state exactly on ``reference`` (pose, velocity, body rates): no feedback."""
    return make_state(
        reference.position, reference.velocity, reference.quaternion, reference.angular_velocity
    )


def test_governor_scales_the_feed_forward_to_keep_the_demand_reachable():
    """On the aggressive reference's pose at a peak of its angular acceleration, with max thrusts
    x 0.6: the full demand (feedback 0 + feed-forward) is out of reach. The governed controller
    flies the certified share sigma of the acceleration feed-forward: its allocation is exact
    (status ok, the wrench produced, every limit kept), a little more would be out of reach;
    without the governor the same demand is cut by the lexicographic allocation.
    """
    structure = _weak_case1(0.6)
    params = ControlParams.from_structure(structure)
    reference = AGGRESSIVE.sample(0.55)
    state = _on_reference(reference)
    out_bare = Controller(params, governor=False).step(state, reference, 0.01)
    governed = Controller(params)
    out = governed.step(state, reference, 0.01)
    assert out_bare.status is not FaultStatus.OK  # the full demand is out of reach
    assert out.status is FaultStatus.OK
    assert 0.0 < out.feedforward_scale < 1.0
    assert out.governor_scale == out.feedforward_scale and out.reference_scale == 1.0
    np.testing.assert_allclose(out.allocation.wrench, out.wrench, atol=1e-6)
    norms = np.linalg.norm(out.forces, axis=1)
    assert np.all(norms <= structure.max_thrusts * (1 + 1e-9))
    # the flown reference carries the scaled accelerations, the pose unchanged
    np.testing.assert_allclose(
        out.reference.angular_acceleration,
        out.feedforward_scale * reference.angular_acceleration,
    )
    np.testing.assert_array_equal(out.reference.quaternion, reference.quaternion)
    # sigma is the certified one: a little more is out of reach
    rest = governed.allocator.reachable_fraction(out.wrench, out_bare.wrench - out.wrench)
    assert rest.fraction < 0.05


def test_governor_shrinks_the_attitude_only_when_the_feedback_is_out_of_reach():
    structure = _weak_case1(0.6)
    controller = Controller(ControlParams.from_structure(structure), governor_rate=1.0)
    reference = AGGRESSIVE.sample(0.55)
    tilted = make_state(reference.position, reference.velocity)  # level, 30 deg off it
    factors = [controller.step(tilted, reference, 0.01) for _ in range(3)]
    assert [out.feedforward_scale for out in factors] == [0.0, 0.0, 0.0]
    np.testing.assert_allclose([out.reference_scale for out in factors], [1.0, 0.99, 0.98])
    on = _on_reference(Hover(tuple(reference.position)).sample(0.0))
    easy = Hover(tuple(reference.position)).sample(0.0)
    out = controller.step(on, easy, 0.01)
    assert out.feedforward_scale == 1.0
    assert controller.reference_governor.factor == pytest.approx(0.98)


def test_min_norm_is_not_governed():
    structure = _weak_case1(0.6)
    controller = Controller(ControlParams.from_structure(structure), allocation="min_norm")
    reference = AGGRESSIVE.sample(0.55)
    out = controller.step(_on_reference(reference), reference, 0.01)
    assert out.reference_scale == 1.0 and out.governor_scale == 1.0
