"""Edges of the thrust-limited and fault-tolerant allocation that the random cases never reach
(issue 20): the limits check, a 0 N weak module, the DEAD_THRUST boundary, the availability's
"nothing stuck" fast path, the bounded method's pinv fast path and the checks of bad input.

Each test's docstring names the bug it was written to catch (checked by planting it).
"""

import dataclasses
import inspect

import numpy as np
import pytest

from modquad_common.geometry import GRAVITY, module_forces
from modquad_common.health import Health
from modquad_common.inventory import load_inventory
from modquad_common.structure import allocation_matrix, FlightStructure
from modquad_ctrl.allocation import AllocationError, AllocationStatus
from modquad_ctrl.fault_tolerant import (
    DEAD_THRUST,
    FaultStatus,
    FaultTolerantAllocator,
    ModuleAvailability,
    UnderActuatedFault,
    updated_availability,
)
from modquad_ctrl.priority import Priority
from modquad_ctrl.thrust_limited import ThrustLimitedAllocator

#: A plus of five equal modules (over-actuated; its centre module sits on the mass centre).
PLUS = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])


@pytest.fixture(scope="module")
def plus():
    return FlightStructure(load_inventory("five_equal"), PLUS, 0.4)


def hover(structure):
    return np.array([0.0, 0.0, structure.total_mass * GRAVITY, 0.0, 0.0, 0.0])


def min_norm_forces(structure, wrench, usable=None):
    """Independent pinv(W) u over the ``usable`` modules (numpy's lstsq, not the allocator)."""
    usable = np.ones(structure.n, bool) if usable is None else usable
    matrix = allocation_matrix(structure.positions[usable])
    forces = np.zeros((structure.n, 3))
    forces[usable] = np.linalg.lstsq(matrix, wrench, rcond=None)[0].reshape(-1, 3)
    return forces


# ------------------------------------------------------------------ ThrustLimitedAllocator


def test_thrust_limited_refuses_each_kind_of_bad_limits(plus):
    """Catches the limits check of ``ThrustLimitedAllocator.allocate`` skipped or weakened
    (``or`` for ``and`` between its parts, ``t < 1`` or ``t <= 0`` for ``t < 0``): a wrong
    length, a nan, an inf and a negative limit are each refused alone; 0 N and 0.5 N pass.
    """
    allocator = ThrustLimitedAllocator.from_structure(plus)
    good = np.full(plus.n, 40.0)
    wrench = hover(plus)
    for bad in (good[:-1], np.append(good, 1.0), good.reshape(1, -1)):
        with pytest.raises(AllocationError, match="limits must be 5 finite thrusts >= 0 N"):
            allocator.allocate(wrench, bad)
    for value in (np.nan, np.inf, -1e-12):
        bad = good.copy()
        bad[2] = value
        with pytest.raises(AllocationError, match="limits must be 5 finite thrusts >= 0 N"):
            allocator.allocate(wrench, bad)
    for low in (0.0, 0.5):  # a module at 0 N or 0.5 N: the other four carry the weight
        limits = good.copy()
        limits[2] = low
        result = allocator.allocate(wrench, limits)
        assert np.linalg.norm(result.forces[2]) <= low
        assert result.status is AllocationStatus.EXACT
        np.testing.assert_allclose(result.wrench, wrench, atol=1e-8)


def test_thrust_limited_allocators_are_distinct_hashable_values(plus):
    """Catches ``eq=False`` or ``frozen=True`` dropped from the dataclass: an allocator is a
    frozen value hashed by identity (it is a cache key of the per-availability preparation),
    so two built from the same structure are different keys and no field can be reassigned.
    """
    first = ThrustLimitedAllocator.from_structure(plus)
    second = ThrustLimitedAllocator.from_structure(plus)
    assert first != second and len({first, second}) == 2 and first == first
    with pytest.raises(dataclasses.FrozenInstanceError):
        first.priority = Priority("torque_first")  # type: ignore[misc]


# ------------------------------------------------------------------ ModuleAvailability


def test_a_weak_module_at_0_newton_is_unusable_like_a_dead_one(plus):
    """Catches the usable rule losing its thrust test (``limits > DEAD_THRUST`` dropped or made
    ``>=``/``< ``): a WEAK module with 0 N (or exactly DEAD_THRUST) available is left out of the
    allocation -- its force is 0 and the others make the wrench, as pinv over the four does --
    while one just above DEAD_THRUST is still driven.
    """
    n = plus.n
    wrench = hover(plus) + np.array([0.5, -0.2, 0.0, 0.1, 0.05, -0.02])
    allocator = FaultTolerantAllocator(plus.positions, plus.max_thrusts, method="min_norm")
    health = np.full(n, Health.HEALTHY)
    health[1] = Health.WEAK
    for weak in (0.0, DEAD_THRUST):
        available = plus.max_thrusts.copy()
        available[1] = weak
        availability = ModuleAvailability(available, health, np.zeros((n, 3)))
        assert availability.usable.tolist() == [True, False, True, True, True]
        assert not availability.all_usable
        out = allocator.allocate(wrench, availability)
        assert out.status is FaultStatus.OK and not out.usable[1]
        np.testing.assert_array_equal(out.forces[1], 0.0)
        expected = min_norm_forces(plus, wrench, availability.usable)
        np.testing.assert_allclose(out.forces, expected, atol=1e-9)
    available = plus.max_thrusts.copy()
    available[1] = 2 * DEAD_THRUST
    assert ModuleAvailability(available, health, np.zeros((n, 3))).usable.all()
    # the smallest max thrust a module may have (limits.MIN_MAX_THRUST, 1 mN) is still usable
    available[1] = 1e-3
    assert ModuleAvailability(available, health, np.zeros((n, 3))).usable.all()


def test_availability_codes_and_shapes_are_checked():
    """Catches the availability checks weakened: a health code outside 0..3 (either end), a
    negative or non-finite thrust, a non-finite stuck force and mismatched shapes are refused;
    the ends 0 and 3 pass.
    """
    ok = {"available_max_thrust": [5.0, 5.0], "health": [0, 3], "stuck_forces": np.zeros((2, 3))}
    availability = ModuleAvailability(**ok)
    assert availability.usable.tolist() == [True, False] and availability.n == 2
    for name, value in (("health", [0, 4]), ("health", [-1, 0])):
        with pytest.raises(AllocationError, match=r"health codes must be in 0..3, got \["):
            ModuleAvailability(**{**ok, name: value})
    for name, value in (
        ("available_max_thrust", [5.0, -1e-9]),
        ("available_max_thrust", [5.0, np.inf]),
        ("available_max_thrust", [np.nan, 5.0]),
        ("stuck_forces", [[0.0, 0.0, np.nan], [0.0, 0.0, 0.0]]),
    ):
        with pytest.raises(AllocationError, match="must be finite and >= 0 N"):
            ModuleAvailability(**{**ok, name: value})
    for name, value in (
        ("available_max_thrust", [5.0]),
        ("available_max_thrust", 5.0),
        ("available_max_thrust", []),
        ("health", [0, 0, 0]),
        ("stuck_forces", np.zeros((2, 2))),
    ):
        with pytest.raises(AllocationError, match="availability needs"):
            ModuleAvailability(**{**ok, name: value})
    with pytest.raises(AllocationError, match="availability needs"):  # (1, 1) is not (n,)
        ModuleAvailability([[5.0]], [0], np.zeros((1, 3)))
    with pytest.raises(AllocationError, match="availability needs"):  # no module at all
        ModuleAvailability(np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros((0, 3)))
    assert ModuleAvailability.healthy([5.0]).n == 1  # one module is an availability
    # the arrays it keeps are its own and read-only
    source = np.array([5.0, 5.0])
    kept = ModuleAvailability(source, [0, 0], np.zeros((2, 3)))
    source[0] = 0.0
    assert kept.available_max_thrust[0] == 5.0
    for array in (kept.available_max_thrust, kept.health, kept.stuck_forces, kept.usable):
        assert not array.flags.writeable
    assert not kept.stuck.flags.writeable and kept.stuck.dtype == bool


def test_an_availability_is_a_frozen_value_with_a_short_repr():
    """Catches ``frozen``/``eq=False`` dropped from ModuleAvailability (the controller keys
    its per-availability preparation on the object, so two equal samples are distinct,
    hashable objects that cannot change) and the derived arrays shown in its repr.
    """
    first = ModuleAvailability.healthy([5.0, 6.0])
    second = ModuleAvailability.healthy([5.0, 6.0])
    assert first != second and len({first, second}) == 2
    with pytest.raises(dataclasses.FrozenInstanceError):
        first.all_usable = False  # type: ignore[misc]
    text = repr(first)
    assert "available_max_thrust" in text
    assert "_usable" not in text and "_stuck" not in text and "all_usable" not in text


def test_nothing_stuck_sample_matches_whatever_the_actuators_are():
    """Catches the "nothing stuck" fast path of ``ModuleAvailability.matches`` broken (its
    ``return True`` made ``False``, or the path skipped, so a healthy structure's actuator states
    are read): with no STUCK module, any actuator sample -- moved, or of another shape --
    matches, so ``updated_availability`` keeps the same object; a changed limit or code does not.
    """
    n = 4
    limits = np.array([10.0, 10.0, 5.0, 10.0])
    health = np.array([0, 0, Health.WEAK, 0])
    current = ModuleAvailability.from_states(limits, health, np.zeros((n, 3)))
    assert not current.stuck.any()
    rng = np.random.default_rng(0)
    for actuators in (rng.uniform(-1.0, 1.0, (n, 3)), np.zeros((n - 1, 3)), np.zeros(0)):
        assert current.matches(limits.copy(), health.copy(), actuators)
        assert updated_availability(current, limits.copy(), health.copy(), actuators) is current
    weaker = limits.copy()
    weaker[2] = 4.0
    assert not current.matches(weaker, health, np.zeros((n, 3)))
    dead = health.copy()
    dead[0] = Health.DEAD
    assert not current.matches(limits, dead, np.zeros((n, 3)))
    changed = updated_availability(current, limits, dead, np.zeros((n, 3)))
    assert changed is not current and changed.health.tolist() == dead.tolist()
    assert updated_availability(None, limits, health, np.zeros((n, 3))) is not current


def test_a_stuck_sample_matches_only_its_frozen_force():
    """Catches the stuck-module comparison of ``matches`` broken (the shape check dropped, the
    stuck mask inverted, a healthy module's actuator compared): the same frozen force matches
    whatever the others do; another stuck force, or a sample of the wrong shape, does not.
    """
    n = 3
    limits = np.full(n, 10.0)
    health = np.array([0, Health.STUCK, 0])
    actuators = np.array([[0.1, 0.2, 3.0], [0.3, -0.2, 4.0], [0.0, 0.0, 1.0]])
    current = ModuleAvailability.from_states(limits, health, actuators)
    np.testing.assert_array_equal(current.stuck_forces[1], module_forces(actuators[1]))
    others_move = actuators.copy()
    others_move[[0, 2]] += 0.3
    assert current.matches(limits, health, others_move)
    stuck_moves = actuators.copy()
    stuck_moves[1, 2] += 0.01
    assert not current.matches(limits, health, stuck_moves)
    assert not current.matches(limits, health, actuators[:2])


def test_describe_names_each_fault_and_its_module():
    """Catches the description mixing up codes or names (1-based index, WEAK with its thrust)."""
    availability = ModuleAvailability(
        [5.0, 2.125, 5.0, 0.0, 5.0], [0, 1, 2, 3, 0], np.zeros((5, 3))
    )
    assert availability.describe() == "module 2 weak (2.12 N), module 3 stuck, module 4 dead"
    ids = ["a", "b", "c", "d", "e"]
    assert availability.describe(ids) == "module b weak (2.12 N), module c stuck, module d dead"
    assert ModuleAvailability.healthy([1.0, 2.0, 3.0]).describe() == "healthy"


# ------------------------------------------------------------------ FaultTolerantAllocator


def test_bounded_fast_path_is_pinv_when_no_limit_binds_and_solves_when_one_does(plus):
    """Catches the bounded method's fast path broken (the squared-norm test against the squared
    limits miscomputed, e.g. ``np.ones(4)`` for the (3,) summing vector, or skipped): every
    module healthy and every pinv(W) u force inside its limit gives exactly pinv(W) u with no
    solve (``result`` None); a limit just below one of those forces is a solve that keeps it.
    """
    wrench = hover(plus) + np.array([1.0, -0.5, 0.0, 0.3, 0.2, 0.1])
    expected = min_norm_forces(plus, wrench)
    peak = np.linalg.norm(expected, axis=1)
    for limits in (peak * 1.01, peak * (1 + 1e-9)):  # inside, and just inside: the fast path
        allocator = FaultTolerantAllocator(plus.positions, limits, method="thrust_limited")
        out = allocator.allocate(wrench)
        assert out.status is FaultStatus.OK and out.result is None
        np.testing.assert_allclose(out.forces, expected, atol=1e-9)
        np.testing.assert_array_equal(out.error, 0.0)
        assert out.usable.all()
    limits = peak * 1.5
    limits[np.argmax(peak)] = 0.99 * peak.max()
    allocator = FaultTolerantAllocator(plus.positions, limits, method="thrust_limited")
    out = allocator.allocate(wrench)
    assert out.result is not None and out.result.iterations > 0
    assert np.all(np.linalg.norm(out.forces, axis=1) <= limits)
    np.testing.assert_allclose(out.wrench, wrench, atol=1e-8)


def test_the_allocator_keeps_the_tighter_of_max_and_available_thrust(plus):
    """Catches ``np.minimum`` of the structure's max thrusts and the available ones made a
    maximum (or either side ignored): a WEAK module's available thrust, and a max thrust
    below a larger "available" one, both bound its force.
    """
    n = plus.n
    wrench = hover(plus) + np.array([2.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    pinv_peak = np.linalg.norm(min_norm_forces(plus, wrench), axis=1)
    max_thrusts = np.full(n, 2.0 * pinv_peak.max())
    max_thrusts[3] = 0.8 * pinv_peak[3]
    available = max_thrusts.copy()
    available[3] = 10 * max_thrusts[3]  # more "available" than the module's max: max binds
    available[1] = 0.7 * pinv_peak[1]  # weak: the available thrust binds
    health = np.zeros(n, dtype=np.int64)
    health[1] = Health.WEAK
    allocator = FaultTolerantAllocator(plus.positions, max_thrusts, method="thrust_limited")
    out = allocator.allocate(wrench, ModuleAvailability(available, health, np.zeros((n, 3))))
    norms = np.linalg.norm(out.forces, axis=1)
    assert norms[3] <= max_thrusts[3] * (1 + 1e-12)
    assert norms[1] <= available[1] * (1 + 1e-12)
    assert out.status is FaultStatus.OK
    np.testing.assert_allclose(out.wrench, wrench, atol=1e-8)


def test_bad_input_to_the_fault_tolerant_allocator_is_refused(plus):
    """Catches the wrapper's checks weakened: a wrench of the wrong shape or non-finite (on the
    unbounded fast path, the bounded one and with a fault), max thrusts of the wrong length,
    negative or non-finite, a priority that is not a Priority, and an availability of another
    size are each refused with a named AllocationError.
    """
    n = plus.n
    wrench = hover(plus)
    faulty = ModuleAvailability(plus.max_thrusts, [Health.DEAD] + [0] * (n - 1), np.zeros((n, 3)))
    for method in ("min_norm", "thrust_limited"):
        allocator = FaultTolerantAllocator(plus.positions, plus.max_thrusts, method=method)
        for availability in (None, faulty):
            with pytest.raises(AllocationError, match="a wrench must be 6 finite numbers"):
                allocator.allocate(np.zeros(5), availability)
            for value in (np.nan, np.inf):
                bad = wrench.copy()
                bad[4] = value
                with pytest.raises(AllocationError, match="a wrench must be 6 finite numbers"):
                    allocator.allocate(bad, availability)
        with pytest.raises(AllocationError, match="availability is for 4 modules"):
            allocator.allocate(wrench, ModuleAvailability.healthy(np.ones(4)))
    for bad in (plus.max_thrusts[:-1], -plus.max_thrusts, plus.max_thrusts * np.nan):
        with pytest.raises(AllocationError, match="max_thrusts must be 5 finite thrusts"):
            FaultTolerantAllocator(plus.positions, bad)
    zero = plus.max_thrusts.copy()
    zero[0] = 0.0
    FaultTolerantAllocator(plus.positions, zero)  # a 0 N module is allowed (a passive one)
    with pytest.raises(AllocationError, match="priority must be a Priority"):
        FaultTolerantAllocator(plus.positions, plus.max_thrusts, priority="weight_first")


def test_no_usable_module_is_an_under_actuation_with_a_thrust_cut(plus):
    """Catches the "no usable module" case mishandled (the empty sub-allocator built, or the
    status not under-actuated): every module dead gives zero forces, the status
    ``under_actuated`` with a reason, and ``reachable_fraction`` raises UnderActuatedFault.
    """
    n = plus.n
    allocator = FaultTolerantAllocator(plus.positions, plus.max_thrusts, method="thrust_limited")
    dead = ModuleAvailability(plus.max_thrusts, np.full(n, Health.DEAD), np.zeros((n, 3)))
    out = allocator.allocate(hover(plus), dead)
    assert out.status is FaultStatus.UNDER_ACTUATED and out.result is None
    np.testing.assert_array_equal(out.forces, 0.0)
    np.testing.assert_array_equal(out.error, hover(plus))
    assert allocator.under_actuated_reason == "after the faults, no usable module is left"
    with pytest.raises(UnderActuatedFault, match="no usable module is left"):
        allocator.reachable_fraction(np.zeros(6), hover(plus), dead)
    # back to healthy: the full set is selected again and the fast path is exact
    healthy = allocator.allocate(hover(plus))
    assert healthy.status is FaultStatus.OK and allocator.under_actuated_reason is None
    np.testing.assert_allclose(healthy.forces, min_norm_forces(plus, hover(plus)), atol=1e-9)


def test_a_stuck_module_is_compensated_by_the_bounded_method_too(plus):
    """Catches the stuck module's frozen force left out of the bounded path (its wrench not
    subtracted, or its force not reported): W F = u with the stuck push included, every
    driven module within its limit.
    """
    n = plus.n
    actuators = np.zeros((n, 3))
    actuators[:, 2] = 1.0
    actuators[2] = [0.3, 0.2, 0.5 * plus.max_thrusts[2]]
    health = np.zeros(n, dtype=np.int64)
    health[2] = Health.STUCK
    availability = ModuleAvailability.from_states(plus.max_thrusts, health, actuators)
    allocator = FaultTolerantAllocator(plus.positions, plus.max_thrusts, method="thrust_limited")
    wrench = hover(plus) + np.array([0.3, 0.0, 0.0, 0.0, 0.1, 0.0])
    out = allocator.allocate(wrench, availability)
    assert out.status is FaultStatus.OK and out.result is not None
    np.testing.assert_array_equal(out.forces[2], module_forces(actuators[2]))
    matrix = allocation_matrix(plus.positions)
    np.testing.assert_allclose(matrix @ out.forces.ravel(), wrench, atol=1e-8)
    np.testing.assert_allclose(out.wrench, matrix @ out.forces.ravel(), atol=1e-12)
    np.testing.assert_allclose(out.error, wrench - out.wrench, atol=1e-12)
    assert np.all(np.linalg.norm(out.forces, axis=1)[out.usable] <= plus.max_thrusts[out.usable])


def test_the_allocators_constructor_and_results_keep_their_contract(plus):
    """Catches the allocator's private state made constructor arguments or shown in its repr
    (``field(init=False, repr=False)`` flipped), and ``frozen``/``eq=False`` dropped from
    FaultAllocation (a result is a frozen record compared by identity: its fields are arrays).
    """
    parameters = list(inspect.signature(FaultTolerantAllocator).parameters)
    assert parameters == ["positions", "max_thrusts", "method", "priority"]
    allocator = FaultTolerantAllocator(plus.positions, plus.max_thrusts, method="thrust_limited")
    text = repr(allocator)
    assert text.startswith("FaultTolerantAllocator(positions=") and "priority=" in text
    for private in ("_usable_key", "_sub", "_under_actuated", "_warm", "_previous"):
        assert private not in text
    for method in ("min_norm", "thrust_limited"):
        allocator = FaultTolerantAllocator(plus.positions, plus.max_thrusts, method=method)
        first, second = allocator.allocate(hover(plus)), allocator.allocate(hover(plus))
        assert first != second and first == first
        with pytest.raises(dataclasses.FrozenInstanceError):
            first.status = FaultStatus.UNDER_ACTUATED  # type: ignore[misc]
    n = plus.n
    faulty = ModuleAvailability(plus.max_thrusts, [Health.DEAD] + [0] * (n - 1), np.zeros((n, 3)))
    slow = allocator.allocate(hover(plus), faulty)  # built by the dataclass __init__
    assert slow != allocator.allocate(hover(plus), faulty)
    with pytest.raises(dataclasses.FrozenInstanceError):
        slow.forces = np.zeros((n, 3))  # type: ignore[misc]


def test_warm_starts_are_kept_across_cycles_and_availabilities_of_one_usable_set(plus):
    """Catches the warm starts lost (the last exact multiplier or lexicographic result not
    kept, or the sub-allocator rebuilt -- its warm starts reset -- when a new availability has
    the same usable modules): the next solve of a nearby problem takes fewer iterations than a
    fresh allocator's, and gives the same forces.
    """
    n = plus.n
    wrench = hover(plus) + np.array([1.0, -0.5, 0.0, 0.3, 0.2, 0.1])
    peak = np.linalg.norm(min_norm_forces(plus, wrench), axis=1)
    k = int(np.argmax(peak))
    limits = np.full(n, 2 * peak.max())
    limits[k] = 0.97 * peak[k]  # one module binds: an exact solve with iterations
    allocator = FaultTolerantAllocator(plus.positions, limits, method="thrust_limited")
    assert allocator.allocate(wrench).result.iterations > 0
    warm = allocator.allocate(wrench * 1.001).result
    cold = FaultTolerantAllocator(plus.positions, limits, method="thrust_limited")
    fresh = cold.allocate(wrench * 1.001).result
    assert warm.iterations < fresh.iterations
    np.testing.assert_allclose(warm.forces, fresh.forces, atol=1e-9)
    # a weak module whose available thrust changes: same usable set, the warm start is kept
    health = np.zeros(n, dtype=np.int64)
    health[k] = Health.WEAK
    allocator = FaultTolerantAllocator(plus.positions, plus.max_thrusts, method="thrust_limited")
    allocator.allocate(wrench, ModuleAvailability(limits, health, np.zeros((n, 3))))
    weaker = ModuleAvailability(0.999 * limits, health, np.zeros((n, 3)))
    warm = allocator.allocate(wrench, weaker).result
    fresh = FaultTolerantAllocator(
        plus.positions, plus.max_thrusts, method="thrust_limited"
    ).allocate(wrench, weaker)
    assert warm.iterations < fresh.result.iterations
    np.testing.assert_allclose(warm.forces, fresh.forces, atol=1e-9)
    # out of reach (every module weak at 80 % of its hover share): the lexicographic stages
    weak = ModuleAvailability(
        np.full(n, 0.8 * plus.total_mass * GRAVITY / n), np.full(n, Health.WEAK), np.zeros((n, 3))
    )
    allocator = FaultTolerantAllocator(plus.positions, plus.max_thrusts, method="thrust_limited")
    first = allocator.allocate(wrench, weak).result
    assert first.levels
    warm = allocator.allocate(wrench * 1.001, weak).result
    fresh = FaultTolerantAllocator(
        plus.positions, plus.max_thrusts, method="thrust_limited"
    ).allocate(wrench * 1.001, weak)
    assert warm.iterations < fresh.result.iterations
    np.testing.assert_allclose(warm.forces, fresh.forces, atol=1e-9)


def test_the_unbounded_method_takes_pinv_whatever_the_limits(plus):
    """Catches the unbounded method (min_norm) sent through the limit check and the bounded
    solve: its healthy path is pinv(W) u with no solve even where a force exceeds its max
    thrust (the simulator saturates it).
    """
    wrench = 4.0 * hover(plus)  # four times the weight: past every max thrust
    allocator = FaultTolerantAllocator(plus.positions, plus.max_thrusts, method="min_norm")
    out = allocator.allocate(wrench)
    assert out.result is None and out.status is FaultStatus.OK
    assert np.any(np.linalg.norm(out.forces, axis=1) > plus.max_thrusts)
    np.testing.assert_allclose(out.forces, min_norm_forces(plus, wrench), atol=1e-9)


def test_under_actuated_refuses_a_non_finite_wrench_and_names_the_line(plus):
    """Catches the wrench check skipped on the under-actuated path (a nan demand then gives nan
    errors instead of an AllocationError) and the collinearity reason lost from
    ``reachable_fraction`` (``or`` made ``and``); a call without an availability is the
    healthy one.
    """
    n = plus.n
    allocator = FaultTolerantAllocator(plus.positions, plus.max_thrusts, method="thrust_limited")
    health = np.zeros(n, dtype=np.int64)
    health[[2, 4]] = Health.DEAD  # left: (-1, 0), (0, 0), (1, 0) -- a line
    line = ModuleAvailability(plus.max_thrusts, health, np.zeros((n, 3)))
    out = allocator.allocate(hover(plus), line)
    assert out.status is FaultStatus.UNDER_ACTUATED
    bad = hover(plus)
    bad[0] = np.nan
    with pytest.raises(AllocationError, match="a wrench must be 6 finite numbers"):
        allocator.allocate(bad, line)
    with pytest.raises(UnderActuatedFault, match="after the faults, .*collinear"):
        allocator.reachable_fraction(np.zeros(6), hover(plus), line)
    default = allocator.reachable_fraction(np.zeros(6), hover(plus))
    explicit = allocator.reachable_fraction(
        np.zeros(6), hover(plus), ModuleAvailability.healthy(plus.max_thrusts)
    )
    assert default.fraction == explicit.fraction == 1.0 and default.reachable
