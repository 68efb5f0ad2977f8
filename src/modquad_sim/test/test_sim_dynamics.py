"""Rigid-body physics of the structure against closed forms."""

import math

import numpy as np
import pytest
from sim_structures import lopsided, square

from modquad_common.body_state import make_state
from modquad_common.geometry import GRAVITY, module_forces, quaternion_to_rotation
from modquad_sim.dynamics import (
    body_wrench,
    derivative,
    extended_wrenches,
    from_extended,
    RigidBodyConstants,
    StructureBody,
    to_extended,
)
from modquad_sim.simulation import hover_command, SimParams, SimState, step


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(b):
    c, s = math.cos(b), math.sin(b)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def run(state, command, params, seconds):
    return step(state, command, params, steps=round(seconds / params.dt))


def test_module_force_is_rx_ry_applied_to_z():
    rng = np.random.default_rng(1)
    u = np.column_stack([rng.uniform(-3, 3, 7), rng.uniform(-3, 3, 7), rng.uniform(0, 60, 7)])
    expected = np.array([rot_x(a) @ rot_y(b) @ [0, 0, t] for a, b, t in u])
    np.testing.assert_allclose(module_forces(u), expected, atol=1e-12)


def test_body_wrench_matches_independent_sum_and_fast_path():
    structure = lopsided()
    body = StructureBody.from_structure(structure)
    rng = np.random.default_rng(2)
    u = np.column_stack([rng.uniform(-1, 1, 5), rng.uniform(-1, 1, 5), rng.uniform(0, 40, 5)])
    forces = module_forces(u)
    expected = np.concatenate(
        [forces.sum(axis=0), np.cross(structure.positions, forces).sum(axis=0)]
    )
    np.testing.assert_allclose(body_wrench(u, body), expected, atol=1e-12)
    shifted = u + np.array([2 * np.pi, -2 * np.pi, 0.0])  # the fast path may see unwrapped angles
    np.testing.assert_allclose(
        extended_wrenches(to_extended(shifted[None]), body)[0], expected, atol=1e-10
    )
    np.testing.assert_array_equal(from_extended(to_extended(u)), u)


def test_hover_forces_keep_the_structure_still():
    structure = lopsided()
    params = SimParams(StructureBody.from_structure(structure))
    command = hover_command(structure)
    state = SimState(make_state((1.0, -2.0, 5.0)), command.copy())
    wrench = body_wrench(command, params.body)
    assert wrench[2] == pytest.approx(structure.total_mass * GRAVITY, rel=1e-14)
    np.testing.assert_allclose(wrench[3:], 0.0, atol=1e-12)
    final = run(state, command, params, 10.0)
    np.testing.assert_allclose(final.body[:3], [1.0, -2.0, 5.0], atol=1e-9)
    np.testing.assert_allclose(final.body[3:6], 0.0, atol=1e-9)
    np.testing.assert_allclose(final.body[10:], 0.0, atol=1e-9)
    np.testing.assert_allclose(final.body[6:10], [1, 0, 0, 0], atol=1e-9)


def test_zero_thrust_is_free_fall():
    structure = square()
    params = SimParams(StructureBody.from_structure(structure))
    zero = np.zeros((4, 3))
    state = SimState(make_state((0.0, 0.0, 100.0), velocity=(0.5, 0.0, 0.0)), zero)
    t = 2.0
    final = run(state, zero, params, t)
    np.testing.assert_allclose(
        final.body[:3], [0.5 * t, 0.0, 100.0 - 0.5 * GRAVITY * t * t], atol=1e-9
    )
    np.testing.assert_allclose(final.body[3:6], [0.5, 0.0, -GRAVITY * t], atol=1e-9)
    after = step(final, zero, params)
    assert (after.body[5] - final.body[5]) / params.dt == pytest.approx(-9.81, abs=1e-9)


def test_angular_acceleration_from_rest_is_inverse_inertia_times_torque():
    structure = lopsided()
    body = StructureBody.from_structure(structure)
    constants = RigidBodyConstants.from_body(body)
    rng = np.random.default_rng(3)
    u = np.column_stack(
        [rng.uniform(-0.5, 0.5, 5), rng.uniform(-0.5, 0.5, 5), rng.uniform(5, 40, 5)]
    )
    forces = module_forces(u)
    torque = np.cross(structure.positions, forces).sum(axis=0)
    quaternion = np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2])
    state = make_state(quaternion=quaternion)
    rates = derivative(state, body_wrench(u, body), constants)
    np.testing.assert_allclose(
        rates[10:], np.linalg.solve(structure.inertia, torque), rtol=1e-12, atol=1e-12
    )
    expected_acc = quaternion_to_rotation(quaternion) @ forces.sum(
        axis=0
    ) / structure.total_mass - [0, 0, GRAVITY]
    np.testing.assert_allclose(rates[3:6], expected_acc, atol=1e-12)


def test_pure_yaw_torque_spins_up_as_tau_over_jzz():
    structure = square()  # modules at (+-h, +-h)
    params = SimParams(StructureBody.from_structure(structure), gravity=0.0)
    thrust = 10.0
    # Tangential forces (counter-clockwise), zero sum: F = T * [sin b, -sin a cos b, cos a cos b].
    u = []
    for x, y, _ in structure.positions:
        if x > 0 and y > 0:
            u.append((0.0, -np.pi / 2, thrust))  # F = (-T, 0, 0)
        elif x < 0 < y:
            u.append((np.pi / 2, 0.0, thrust))  # F = (0, -T, 0)
        elif x < 0 and y < 0:
            u.append((0.0, np.pi / 2, thrust))  # F = (T, 0, 0)
        else:
            u.append((-np.pi / 2, 0.0, thrust))  # F = (0, T, 0)
    u = np.array(u)
    half = structure.module_size / 2
    tau = 4 * half * thrust
    np.testing.assert_allclose(body_wrench(u, params.body), [0, 0, 0, 0, 0, tau], atol=1e-12)
    t = 1.0
    final = run(SimState(make_state((0, 0, 10.0)), u.copy()), u, params, t)
    alpha = tau / structure.inertia[2, 2]
    np.testing.assert_allclose(final.body[10:], [0, 0, alpha * t], atol=1e-10)
    yaw = 0.5 * alpha * t * t
    np.testing.assert_allclose(
        final.body[6:10], [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)], atol=1e-10
    )
    np.testing.assert_allclose(final.body[:6], [0, 0, 10.0, 0, 0, 0], atol=1e-10)


def _spin(seconds, check_every):
    structure = lopsided()
    params = SimParams(StructureBody.from_structure(structure), gravity=0.0)
    zero = np.zeros((structure.n, 3))
    state = SimState(make_state((0, 0, 10.0), rates=(1.0, -0.5, 2.0)), zero)
    J = structure.inertia

    def invariants(s):
        w = s.body[10:]
        R = quaternion_to_rotation(s.body[6:10])
        return 0.5 * w @ J @ w, R @ J @ w

    energy0, momentum0 = invariants(state)
    norms = []
    for _ in range(round(seconds / params.dt / check_every)):
        state = step(state, zero, params, steps=check_every)
        norms.append(np.linalg.norm(state.body[6:10]))
    return state, energy0, momentum0, invariants(state), np.array(norms)


def test_torque_free_spin_keeps_energy_and_angular_momentum_and_unit_quaternion_over_60s():
    state, energy0, momentum0, (energy, momentum), norms = _spin(60.0, 100)
    assert abs(energy / energy0 - 1) < 1e-9
    np.testing.assert_allclose(momentum, momentum0, rtol=0, atol=1e-9 * np.linalg.norm(momentum0))
    # the spin is not about a principal axis: the body rates really changed
    assert np.linalg.norm(state.body[10:] - [1.0, -0.5, 2.0]) > 0.1
    np.testing.assert_allclose(norms, 1.0, atol=1e-14)


def test_rk4_converges_at_fourth_order():
    structure = lopsided()
    params_of = lambda dt: SimParams(StructureBody.from_structure(structure), dt=dt)  # noqa: E731
    # smooth: constant command, actuators lag from zero (exact exponentials), no saturation,
    # far from the ground; strong rotation and translation.
    command = hover_command(structure) * 1.3
    command[:, 0] = [0.3, -0.2, 0.1, 0.25, -0.3]
    command[:, 1] = [-0.1, 0.2, 0.3, -0.25, 0.15]
    start = SimState(make_state((0, 0, 1000.0), rates=(0.5, -0.3, 0.8)), np.zeros((5, 3)))

    def final(dt):
        return run(start, command, params_of(dt), 1.0).body

    reference = final(1 / 1600)
    errors = [np.linalg.norm(final(dt) - reference) for dt in (1 / 25, 1 / 50, 1 / 100)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 3.7) & (orders < 4.4)), (errors, orders)
