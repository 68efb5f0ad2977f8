"""Lexicographic thrust-limited allocation (modquad_ctrl.priority): each level against an
independent SOCP (clarabel) on the seeded cases of ``allocation_cases``, issue 15's 29 + 1 line,
the lateral-limited stage, world z vs structure z, and the reachability certificate.
"""

from allocation_cases import line_case, random_cases
from level_reference import level_reference
import numpy as np
import pytest
from reference_socp import max_fraction_socp, min_norm_socp

from modquad_common.geometry import quaternion_to_rotation
from modquad_common.health import Health
from modquad_ctrl.allocation import AllocationError, AllocationStatus
from modquad_ctrl.dual_solver import RADIUS_MARGIN
from modquad_ctrl.fault_tolerant import FaultStatus, FaultTolerantAllocator, ModuleAvailability
from modquad_ctrl.priority import (
    allocate_limited,
    level_bases,
    Priority,
    PRIORITY_MARGIN,
    PRIORITY_ORDERS,
    PriorityError,
    REFILL_RESOLUTION,
)
from modquad_ctrl.reachability import largest_reachable_fraction, SEARCH_TOLERANCE
from modquad_ctrl.thrust_limited import ThrustLimitedAllocator
from modquad_ctrl.trajectories import euler_quaternion

#: The seeded cases every level is proven on (n = 4..30, the regimes of allocation_cases).
CASES = random_cases(120, seed=15)
#: Absolute slack for clarabel's own accuracy (its tolerance is set to 1e-10).
SOCP_SLACK = 1e-6


def _allocate(case, order, margin=PRIORITY_MARGIN):
    a = case.allocator
    return allocate_limited(
        a.matrix,
        a.pseudo_inverse,
        case.limits,
        case.wrench,
        up=case.up,
        order=order,
        margin=margin,
    )


def _assert_levels(case, result, margin):
    """Every level, the anchor, the refill and the forces against the SOCP references."""
    matrix, scale = case.allocator.matrix, 1.0 + case.weight
    backoff = max(margin, SEARCH_TOLERANCE)
    reference = level_reference(matrix, case.limits, case.wrench, result, backoff)
    last = len(reference.levels) - 1
    for index, level in enumerate(reference.levels):
        # a cut level keeps at least (1 - eps) of the largest fraction given the levels above,
        # eps = margin + SEARCH_TOLERANCE (the last level: SEARCH_TOLERANCE), and never more
        eps = (0.0 if index == last else backoff) + SEARCH_TOLERANCE
        assert level.kept >= (1.0 - eps) * level.best - SOCP_SLACK, (case.name, level)
        assert level.kept <= level.best + SOCP_SLACK, (case.name, level)
        assert level.bound >= level.best - SOCP_SLACK, (case.name, level)  # certified
        assert level.anchor_error <= 1e-5 * scale, (case.name, level)
        assert level.zero_rejected, (case.name, level)
    # the refill: its maximum to the relative tolerance, or to REFILL_RESOLUTION absolute
    shortfall = reference.refill_best - reference.refill
    assert shortfall <= max(2 * SEARCH_TOLERANCE * reference.refill_best, REFILL_RESOLUTION)
    assert reference.refill <= reference.refill_best + SOCP_SLACK
    assert reference.wrench_error <= 1e-8 * scale, case.name
    assert reference.limit_excess <= 0.0, case.name
    # the status names the first level of the order that was cut
    cut = [level.name for level in result.levels if level.fraction < 1.0]
    names = {"weight": "weight_limited", "torque": "torque_limited", "lateral": "lateral_limited"}
    assert result.status.value == (names[cut[0]] if cut else "exact")


@pytest.mark.slow
@pytest.mark.parametrize("margin", [PRIORITY_MARGIN, 0.002])
@pytest.mark.parametrize("order", list(PRIORITY_ORDERS))
def test_each_level_matches_its_socp(order, margin):
    statuses = set()
    for case in CASES:
        result = _allocate(case, order, margin)
        statuses.add(result.status)
        if result.status is AllocationStatus.EXACT:
            # reachable: W F = u with the min-norm forces (clarabel's QP)
            np.testing.assert_allclose(result.wrench, case.wrench, atol=1e-9 * (1.0 + case.weight))
            radii = case.limits * (1.0 - RADIUS_MARGIN)
            forces, _ = min_norm_socp(case.allocator.matrix, radii, case.wrench, 1e-10)
            assert forces is not None
            assert np.sum(result.forces**2) <= np.sum(forces**2) * (1 + 1e-6) + 1e-9
            continue
        _assert_levels(case, result, margin)
    assert statuses == set(AllocationStatus)  # every status, the lateral-limited one too


@pytest.mark.parametrize("order", list(PRIORITY_ORDERS))
def test_lateral_limited_stage_keeps_weight_and_torque_exactly(order):
    """Catches the lateral-limited stage broken or never reached (issue 20: random limits gave
    0 lateral cases in 60; e.g. its status mapped to another, or one lateral direction lost
    from ``level_bases``): on cases whose limits lie between the (world-z force + torque) peak
    and the full demand, the status is lateral_limited, weight support and torque are exact
    and the lateral fraction is clarabel's maximum.
    """
    # limits between the (world-z force + torque) peak and the full demand, on purpose (the
    # cases where the lateral demand does not itself make the demand easier)
    lateral = [
        case
        for case in CASES
        if case.regime == "lateral" and case.gauges["full"] > 1.001 * case.gauges["upright"]
    ]
    assert len(lateral) >= 20
    for case in lateral:
        result = _allocate(case, order)
        assert result.status is AllocationStatus.LATERAL_LIMITED, case.name
        bases = level_bases(case.up)
        for name in ("weight", "torque"):
            np.testing.assert_allclose(
                bases[name].T @ result.wrench,
                bases[name].T @ case.wrench,
                atol=1e-8 * (1.0 + case.weight),
            )
        # the lateral force: the largest fraction of its demand with the rest exact (clarabel)
        fixed = case.wrench - bases["lateral"] @ (bases["lateral"].T @ case.wrench)
        best = max_fraction_socp(
            case.allocator.matrix,
            case.limits * (1.0 - RADIUS_MARGIN),
            fixed,
            case.wrench - fixed,
            1e-10,
        )
        assert best - 2 * SEARCH_TOLERANCE - SOCP_SLACK <= result.scale <= best + SOCP_SLACK
        _assert_levels(case, result, PRIORITY_MARGIN)


def test_line_case_keeps_full_weight_support_weight_first():
    case = line_case()
    result = _allocate(case, "weight_first")
    assert result.status is AllocationStatus.TORQUE_LIMITED
    weight, torque, lateral = result.levels
    assert weight.name == "weight" and weight.kept == 1.0 and weight.fraction == 1.0
    np.testing.assert_allclose(result.wrench[2], case.weight, rtol=1e-12)  # all of M g
    # the roll torque: the most the line can give while carrying the weight (~21 %)
    assert 0.2 < torque.fraction < 0.22
    assert lateral.fraction == 1.0  # and the lateral force on top, in full
    np.testing.assert_allclose(result.wrench[:2], case.wrench[:2], atol=1e-8)
    _assert_levels(case, result, PRIORITY_MARGIN)


def test_line_case_torque_first_gives_up_the_weight():
    # the full roll torque of the 29 + 1 line needs the line modules pushing down: torque first
    # keeps it and leaves -300 N of "weight support" (why weight_first is the default)
    case = line_case()
    result = _allocate(case, "torque_first")
    assert result.status is AllocationStatus.WEIGHT_LIMITED
    np.testing.assert_allclose(result.wrench[3:], case.wrench[3:], atol=1e-8)
    assert result.wrench[2] < -250.0
    _assert_levels(case, result, PRIORITY_MARGIN)


def test_weight_support_is_along_world_z_not_structure_z():
    # tilted 25 deg and asked for hover plus a large horizontal push: the allocator keeps the
    # force along R^T e_z (all of M g) and cuts the horizontal part; along structure z (the old
    # priority) the weight's tilted share counts as lateral and is cut with it
    cells = np.array([[i % 4, i // 4] for i in range(12)], dtype=float)
    allocator = ThrustLimitedAllocator(
        np.column_stack([0.4 * (cells - cells.mean(axis=0)), np.zeros(12)])
    )
    rotation = quaternion_to_rotation(euler_quaternion(np.radians(25.0), 0.0, 0.0))
    up = rotation.T @ [0.0, 0.0, 1.0]
    limits = np.full(allocator.n, 40.0)
    weight = 0.8 * limits.sum()  # 80 % of the thrust carries the weight
    world_force = np.array([0.0, 0.9 * weight, weight])  # |f| = 1.08 of the thrust
    wrench = np.concatenate([rotation.T @ world_force, np.zeros(3)])
    world = allocate_limited(allocator.matrix, allocator.pseudo_inverse, limits, wrench, up=up)
    structure = allocate_limited(allocator.matrix, allocator.pseudo_inverse, limits, wrench)
    assert world.status is structure.status is AllocationStatus.LATERAL_LIMITED
    np.testing.assert_allclose(world.wrench[:3] @ up, weight, rtol=1e-9)
    assert structure.wrench[:3] @ up < 0.99 * weight


def test_collinear_modules_are_rejected_before_any_priority():
    with pytest.raises(AllocationError, match="collinear"):
        ThrustLimitedAllocator(line_case().allocator.positions[:29])


def test_priority_options_are_checked():
    case = CASES[0]
    a = case.allocator
    with pytest.raises(PriorityError, match="priority order"):
        allocate_limited(a.matrix, a.pseudo_inverse, case.limits, case.wrench, order="lateral")
    with pytest.raises(PriorityError, match="margin"):
        allocate_limited(a.matrix, a.pseudo_inverse, case.limits, case.wrench, margin=1.0)
    with pytest.raises(PriorityError, match="up"):
        allocate_limited(a.matrix, a.pseudo_inverse, case.limits, case.wrench, up=np.zeros(3))
    with pytest.raises(AllocationError, match="priority order"):
        FaultTolerantAllocator(a.positions, case.limits, priority=Priority("up_first"))


def test_warm_started_stages_give_the_same_allocation():
    unreachable = [case for case in CASES if case.regime == "torque"][:6]
    for case in unreachable:
        a = case.allocator
        first = _allocate(case, "weight_first")
        nudged = case.wrench * 1.001
        args = (a.matrix, a.pseudo_inverse, case.limits, nudged)
        warm = allocate_limited(*args, up=case.up, previous=first)
        cold = allocate_limited(*args, up=case.up)
        assert warm.status is cold.status
        for w, c in zip(warm.levels, cold.levels, strict=True):
            assert abs(w.kept - c.kept) <= 1e-6 + 2 * PRIORITY_MARGIN * SEARCH_TOLERANCE
        np.testing.assert_allclose(warm.wrench, cold.wrench, atol=1e-5 * (1.0 + case.weight))


def test_reachability_certificate_brackets_the_socp_maximum():
    for case in CASES[:40]:
        a = case.allocator
        fixed = np.concatenate([case.weight * 0.3 * case.up, np.zeros(3)])
        result = largest_reachable_fraction(a.matrix, case.limits, fixed, case.wrench - fixed)
        best = max_fraction_socp(
            a.matrix, case.limits * (1.0 - RADIUS_MARGIN), fixed, case.wrench - fixed, 1e-10
        )
        assert result.reachable
        assert result.fraction <= best + SOCP_SLACK <= result.upper_bound + 2 * SOCP_SLACK
        assert result.fraction >= (1.0 - 2 * SEARCH_TOLERANCE) * best - SOCP_SLACK
        target = fixed + result.fraction * (case.wrench - fixed)
        np.testing.assert_allclose(
            a.matrix @ result.forces.ravel(), target, atol=1e-8 * (1.0 + case.weight)
        )
        assert np.all(np.linalg.norm(result.forces, axis=1) <= case.limits)
        if result.upper_bound < 1.0:  # the multiplier proves a little more out of reach
            lam = result.multiplier
            beyond = fixed + (result.upper_bound + 1e-9) * (case.wrench - fixed)
            support = case.limits @ np.linalg.norm((lam @ a.matrix).reshape(-1, 3), axis=1)
            assert lam @ beyond > support * (1.0 - RADIUS_MARGIN)


def test_fault_tolerant_reachable_fraction_counts_the_stuck_module():
    case = CASES[1]
    n = case.allocator.n
    health = np.zeros(n, dtype=np.int64)
    health[0] = Health.STUCK
    stuck = np.zeros((n, 3))
    stuck[0] = [0.0, 0.0, 0.5 * case.limits[0]]
    availability = ModuleAvailability(case.limits, health, stuck)
    allocator = FaultTolerantAllocator(case.allocator.positions, case.limits)
    fixed = np.concatenate([0.5 * case.weight * case.up, np.zeros(3)])
    result = allocator.reachable_fraction(fixed, case.wrench - fixed, availability)
    target = fixed + result.fraction * (case.wrench - fixed)
    usable = availability.usable
    pushed = case.allocator.matrix[:, :3] @ stuck[0]
    sub = ThrustLimitedAllocator(case.allocator.positions[usable])
    np.testing.assert_allclose(
        sub.matrix @ result.forces.ravel() + pushed, target, atol=1e-8 * (1 + case.weight)
    )
    out = allocator.allocate(target, availability, case.up)
    assert out.status is FaultStatus.OK  # the certified fraction is reachable


def test_a_lateral_line_reachable_only_beyond_its_end_falls_back_to_its_anchor():
    # seed 7 case 57: with the weight support and torque kept whole, the lateral line from 0
    # enters the reachable set only at s ~ 2.6 (the allocator took the forces there for s = 1,
    # status "exact" with a 70 N wrench error); now the anchor-0 line is rejected and the level
    # starts from the torque stage's forces
    case = random_cases(58, seed=7)[57]
    result = _allocate(case, "weight_first")
    assert result.status is AllocationStatus.LATERAL_LIMITED
    assert not result.levels[2].anchor_zero
    _assert_levels(case, result, PRIORITY_MARGIN)
