"""Thrust-limited and fault-tolerant allocation, and gimbal-continuous inverse kinematics."""

import clarabel
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
import scipy.sparse as sp

from modquad_common.geometry import GRAVITY, wrap_angle
from modquad_common.geometry import module_forces as forward_kinematics
from modquad_common.health import Health
from modquad_common.inventory import load_inventory
from modquad_common.module_model import random_inventory
from modquad_common.structure import FlightStructure, random_layout
from modquad_ctrl.allocation import AllocationStatus, inverse_kinematics, MinNormAllocator
from modquad_ctrl.dual_solver import solve_dual
from modquad_ctrl.fault_tolerant import FaultStatus, FaultTolerantAllocator, ModuleAvailability
from modquad_ctrl.priority import Priority
from modquad_ctrl.thrust_limited import ThrustLimitedAllocator

T_CELLS = np.array([[0, 0], [1, 0], [2, 0], [1, 1]])  # a T: module 4 off the line of 1-3


def over_actuated(n: int, rng: np.random.Generator) -> FlightStructure:
    while True:
        structure = FlightStructure(random_inventory(n, rng, 0.4), random_layout(n, rng), 0.4)
        if structure.over_actuated:
            return structure


def reachable_by_clarabel(
    allocator: MinNormAllocator, limits: np.ndarray, wrench: np.ndarray
) -> bool:
    """Independent feasibility check: W F = wrench with |F_i| <= T_i (SOCP, clarabel)."""
    return solve_with_clarabel(
        allocator, limits, wrench, sp.csc_matrix((3 * allocator.n,) * 2)
    ).status == (clarabel.SolverStatus.Solved)


def solve_with_clarabel(
    allocator: MinNormAllocator, limits: np.ndarray, wrench: np.ndarray, quadratic: sp.csc_matrix
):
    """Min 1/2 F^T quadratic F s.t. W F = wrench, |F_i| <= T_i (one SOCP per module, clarabel)."""
    n = allocator.n
    cone_rows = sp.lil_matrix((4 * n, 3 * n))
    for i in range(n):
        for j in range(3):
            cone_rows[4 * i + 1 + j, 3 * i + j] = -1.0
    a = sp.vstack([sp.csc_matrix(allocator.matrix), cone_rows.tocsc()]).tocsc()
    b = np.concatenate([wrench, np.zeros(4 * n)])
    b[6::4] = limits
    options = clarabel.DefaultSettings()
    options.verbose = False
    return clarabel.DefaultSolver(
        quadratic,
        np.zeros(3 * n),
        a,
        b,
        [clarabel.ZeroConeT(6)] + [clarabel.SecondOrderConeT(4)] * n,
        options,
    ).solve()


def demand(structure: FlightStructure, rng: np.random.Generator, scale: float) -> np.ndarray:
    weight = structure.total_mass * GRAVITY
    lateral = rng.normal(size=2) * 0.2 * weight * scale
    torque = rng.normal(size=3) * 0.05 * weight * scale
    return np.concatenate([lateral, [weight * (0.8 + 0.4 * rng.random())], torque])


@settings(max_examples=25, deadline=None)
@given(st.integers(3, 14), st.integers(0, 2**32 - 1))
def test_equals_pinv_when_no_limit_binds(n, seed):
    rng = np.random.default_rng(seed)
    structure = over_actuated(n, rng)
    allocator = ThrustLimitedAllocator.from_structure(structure)
    wrench = demand(structure, rng, 1.0)
    min_norm = allocator.forces(wrench)
    limits = np.linalg.norm(min_norm, axis=1) * 1.5 + 1e-3
    np.testing.assert_array_equal(allocator.allocate(wrench, limits).forces, min_norm)  # fast path
    # the dual solver itself (no fast path) reaches the same point
    solve = solve_dual(allocator.matrix, limits, wrench, start=np.ones(6))
    assert solve.reachable
    np.testing.assert_allclose(solve.forces, min_norm, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.integers(4, 14), st.integers(0, 2**32 - 1), st.floats(0.5, 0.98))
def test_binding_limits_keep_the_wrench_and_every_limit(n, seed, tightness):
    rng = np.random.default_rng(seed)
    structure = over_actuated(n, rng)
    allocator = ThrustLimitedAllocator.from_structure(structure)
    wrench = demand(structure, rng, 1.0)
    peak = np.linalg.norm(allocator.forces(wrench), axis=1)
    limits = np.minimum(peak, tightness * peak.max()) + rng.random(n) * 0.05 * peak.max()
    result = allocator.allocate(wrench, limits)
    norms = np.linalg.norm(result.forces, axis=1)
    assert np.all(np.isfinite(result.forces))
    assert np.all(norms <= limits)
    np.testing.assert_allclose(result.wrench, allocator.matrix @ result.forces.ravel())
    np.testing.assert_allclose(result.error, wrench - result.wrench)
    if result.status is AllocationStatus.EXACT:
        np.testing.assert_allclose(
            result.wrench, wrench, atol=1e-9 * max(1.0, np.linalg.norm(wrench))
        )
        # optimality: no feasible point with a smaller norm along any null-space direction
        null = np.linalg.svd(allocator.matrix)[2][6:]
        for direction in null[:5]:
            for step in (1e-4, -1e-4):
                other = result.forces.ravel() + step * direction * np.linalg.norm(result.forces)
                if np.all(np.linalg.norm(other.reshape(n, 3), axis=1) <= limits):
                    assert np.sum(other**2) >= np.sum(result.forces**2) - 1e-9
    else:
        assert not reachable_by_clarabel(allocator, limits, wrench * (1 - 1e-6))


def test_limited_optimum_matches_the_socp_solver():
    rng = np.random.default_rng(3)
    structure = over_actuated(12, rng)
    allocator = ThrustLimitedAllocator.from_structure(structure)
    wrench = demand(structure, rng, 1.0)
    peak = np.linalg.norm(allocator.forces(wrench), axis=1)
    # the most loaded modules capped at 90 % of the peak, the others with headroom
    limits = np.where(peak > 0.9 * peak.max(), 0.9 * peak.max(), 2.0 * peak.max())
    assert reachable_by_clarabel(allocator, limits, wrench)
    result = allocator.allocate(wrench, limits)
    assert result.status is AllocationStatus.EXACT and result.iterations > 0
    solution = solve_with_clarabel(
        allocator, limits, wrench, sp.identity(3 * allocator.n, format="csc")
    )
    np.testing.assert_allclose(result.forces.ravel(), np.array(solution.x), atol=1e-5 * peak.max())


def test_warm_start_gives_the_same_answer():
    rng = np.random.default_rng(7)
    structure = over_actuated(30, rng)
    allocator = ThrustLimitedAllocator.from_structure(structure)
    wrench = demand(structure, rng, 1.0)
    peak = np.linalg.norm(allocator.forces(wrench), axis=1)
    limits = np.where(peak > 0.9 * peak.max(), 0.9 * peak.max(), 2.0 * peak.max())
    cold = allocator.allocate(wrench, limits)
    assert cold.status is AllocationStatus.EXACT and cold.iterations > 0
    warm = allocator.allocate(wrench * 1.001, limits, cold.multiplier)
    again = allocator.allocate(wrench * 1.001, limits)
    np.testing.assert_allclose(warm.forces, again.forces, atol=1e-9)
    assert warm.iterations <= again.iterations


def test_ik_never_jumps_on_a_smooth_path_through_negative_fz():
    # a loop in the y-z plane (F_z from +5 to -5 and back) with a small F_x: away from +-x
    s = np.linspace(0.0, 4.0 * np.pi, 4001)
    path = np.column_stack([0.3 * np.sin(0.5 * s), 5.0 * np.sin(s), 5.0 * np.cos(s)])
    previous = None
    angles = []
    for force in path:
        command = inverse_kinematics(force[None, :], previous)
        np.testing.assert_allclose(forward_kinematics(command)[0], force, atol=1e-12)
        previous = command
        angles.append(command[0, :2])
    jumps = np.abs(wrap_angle(np.diff(np.array(angles), axis=0)))
    assert jumps.max() < np.pi / 2
    assert jumps.max() < 0.05  # a fine sampling gives small steps everywhere


def test_ik_holds_tilt_along_x_and_angles_at_zero_thrust():
    previous = np.array([[0.7, 0.2, 3.0]])
    along_x = inverse_kinematics(np.array([[4.0, 0.0, 0.0]]), previous)
    assert along_x[0, 0] == pytest.approx(0.7)
    assert along_x[0, 1] == pytest.approx(np.pi / 2)
    np.testing.assert_allclose(forward_kinematics(along_x)[0], [4.0, 0.0, 0.0], atol=1e-12)
    idle = inverse_kinematics(np.zeros((1, 3)), previous)
    np.testing.assert_array_equal(idle, [[0.7, 0.2, 0.0]])


def test_ik_takes_the_nearer_solution():
    force = np.array([[0.0, 0.0, -2.0]])  # pointing down: (pi, 0) or (0, pi)
    near_twist = inverse_kinematics(force, np.array([[0.1, 3.0]]))
    near_tilt = inverse_kinematics(force, np.array([[3.0, 0.1]]))
    assert abs(wrap_angle(near_twist[0, 1] - np.pi)) < 1e-12 and abs(near_twist[0, 0]) < 1e-12
    assert abs(wrap_angle(near_tilt[0, 0] - np.pi)) < 1e-12 and abs(near_tilt[0, 1]) < 1e-12


def _case1():
    modules = load_inventory("case1")
    cells = np.array([[i % 6, i // 6] for i in range(len(modules))])
    return FlightStructure(modules, cells, 0.4)


def test_stuck_module_force_is_compensated_exactly():
    structure = _case1()
    n = structure.n
    allocator = FaultTolerantAllocator(structure.positions, structure.max_thrusts)
    weight = structure.total_mass * GRAVITY
    wrench = np.array([0.5, -0.3, weight, 0.2, -0.1, 0.05])
    actuators = np.zeros((n, 3))
    actuators[:, 2] = 1.0
    actuators[4] = [0.4, -0.3, 0.9 * structure.max_thrusts[4]]  # frozen tilted
    health = np.zeros(n, dtype=np.int64)
    health[4] = Health.STUCK
    availability = ModuleAvailability.from_states(structure.max_thrusts, health, actuators)
    out = allocator.allocate(wrench, availability)
    assert out.status is FaultStatus.OK
    np.testing.assert_array_equal(out.forces[4], forward_kinematics(actuators[4]))
    np.testing.assert_allclose(
        MinNormAllocator(structure.positions).matrix @ out.forces.ravel(), wrench, atol=1e-9
    )
    assert not out.usable[4]


def test_dead_and_weak_modules_get_what_they_can_give():
    structure = _case1()
    n = structure.n
    allocator = FaultTolerantAllocator(structure.positions, structure.max_thrusts)
    weight = structure.total_mass * GRAVITY
    wrench = np.array([0.0, 0.0, weight, 0.0, 0.0, 0.0])
    available = structure.max_thrusts.copy()
    health = np.zeros(n, dtype=np.int64)
    health[0], available[0] = Health.DEAD, 0.0
    health[7], available[7] = Health.WEAK, 0.1 * structure.max_thrusts[7]
    out = allocator.allocate(wrench, ModuleAvailability(available, health, np.zeros((n, 3))))
    assert out.status is FaultStatus.OK
    np.testing.assert_array_equal(out.forces[0], 0.0)
    assert np.linalg.norm(out.forces[7]) <= available[7]
    np.testing.assert_allclose(out.wrench, wrench, atol=1e-9)


def test_weight_not_carried_keeps_attitude_and_cuts_vertical():
    # torque first: the attitude is kept exactly, the weight support cut to the most the limits
    # allow with it (modquad_ctrl.priority; weight_first is tested in test_ctrl_priority)
    structure = _case1()
    n = structure.n
    allocator = FaultTolerantAllocator(
        structure.positions,
        structure.max_thrusts,
        priority=Priority("torque_first"),
    )
    weight = structure.total_mass * GRAVITY
    wrench = np.array([0.3, 0.0, weight, 0.1, 0.0, 0.0])
    available = 0.8 * weight / n * np.ones(n)  # all weak: 80 % of the weight in total
    out = allocator.allocate(
        wrench, ModuleAvailability(available, np.full(n, Health.WEAK), np.zeros((n, 3)))
    )
    assert out.status is FaultStatus.WEIGHT_NOT_CARRIED
    np.testing.assert_allclose(out.wrench[3:], wrench[3:], atol=1e-9)
    # the lateral force is no longer dropped: it is kept, the lowest level, in full here
    np.testing.assert_allclose(out.wrench[:2], wrench[:2], atol=1e-9)
    # the largest vertical force with that torque (the mass centre is off the layout's centre,
    # so less than the 80 % total): a little more is out of reach
    assert 0.5 * weight < out.wrench[2] < 0.8 * weight
    more = out.wrench.copy()
    more[2] += 1e-3 * weight
    assert not reachable_by_clarabel(MinNormAllocator(structure.positions), available, more)
    assert np.all(np.linalg.norm(out.forces, axis=1) <= available)


def test_collinear_after_a_fault_is_a_named_under_actuation():
    modules = load_inventory("five_equal")[:4]
    structure = FlightStructure(modules, T_CELLS, 0.4)
    allocator = FaultTolerantAllocator(structure.positions, structure.max_thrusts)
    health = np.array([0, 0, 0, Health.DEAD])
    available = structure.max_thrusts.copy()
    available[3] = 0.0
    out = allocator.allocate(
        [0, 0, structure.total_mass * GRAVITY, 0, 0, 0],
        ModuleAvailability(available, health, np.zeros((4, 3))),
    )
    assert out.status is FaultStatus.UNDER_ACTUATED
    assert "collinear" in allocator.under_actuated_reason
    np.testing.assert_array_equal(out.forces, 0.0)


def test_non_finite_state_gets_the_open_loop_descent_of_the_last_good_attitude():
    """The failsafe of a non-finite state is the open-loop descent (issue 15; it was the hover
    wrench, which held a blind structure in the air): the last good attitude, a world-z force
    below the weight while the descent speeds up to the touchdown speed, the weight once it
    descends at that speed; its torque takes back, on the dead-reckoned rates, what the last
    tracking command applied since the last good state.
    """
    from modquad_common.body_state import make_state
    from modquad_common.geometry import quaternion_to_rotation
    from modquad_ctrl.controller import Controller, ControlParams
    from modquad_ctrl.flight_phases import PhaseSettings
    from modquad_ctrl.safe_actions import BLIND_RATE_RESPONSE
    from modquad_ctrl.trajectories import euler_quaternion, Hover

    structure = _case1()
    controller = Controller(ControlParams.from_structure(structure))
    settings = PhaseSettings()
    tilted = euler_quaternion(0.1, -0.05, 0.3)
    reference = Hover((0.0, 0.0, 1.0)).sample(0.0)
    tracking = controller.step(make_state((0, 0, 1), quaternion=tilted), reference, 0.01)
    bad = make_state((0, 0, 1))
    bad[0] = np.nan
    out = controller.step(bad, reference, 0.01)
    weight = structure.total_mass * GRAVITY
    first = weight - structure.total_mass * settings.landing_acceleration  # speeding up
    # the rates and rotation the held tracking torque gave in 0.01 s, and the loop on them
    inertia = structure.inertia
    angular = np.linalg.solve(inertia, tracking.allocation.wrench[3:6])
    rates = angular * 0.01
    np.testing.assert_allclose(
        out.wrench[3:], inertia @ (-rates / BLIND_RATE_RESPONSE), rtol=1e-9, atol=1e-12
    )
    rotation = quaternion_to_rotation(tilted)
    world = rotation @ out.wrench[:3]
    np.testing.assert_allclose(np.linalg.norm(world), first, rtol=1e-9)
    assert np.linalg.norm(world[:2]) < 1e-3 * first  # along world z up to the tiny rotation
    np.testing.assert_allclose(out.allocation.wrench, out.wrench, atol=1e-6)
    assert out.safe_action == "open-loop descent"
    for _ in range(300):  # 3 s: at the touchdown speed, the rates taken back
        out = controller.step(bad, reference, 0.01)
    # the weight, along world z of the estimated attitude (the held one turned by what the
    # held torque turned it)
    assert np.linalg.norm(out.wrench[:3]) == pytest.approx(weight, rel=1e-4)
    assert np.linalg.norm(out.wrench[3:]) < 1e-3 * np.linalg.norm(tracking.wrench[3:])
    assert np.all(np.isfinite(out.command))
