"""The allocation contract: every method of the one table (``allocators.ALLOCATORS``) is found
there, follows :class:`~modquad_ctrl.allocation.Allocator`, and runs under the fault-tolerant
wrapper. Every class of modquad_ctrl that declares an allocation method must be registered.
"""

import importlib
import inspect
import pkgutil

import numpy as np
import pytest

from modquad_common.geometry import GRAVITY
from modquad_common.inventory import load_inventory
from modquad_common.structure import allocation_matrix, FlightStructure
import modquad_ctrl
from modquad_ctrl.allocation import AllocationError, AllocationStatus, UnderActuatedError
from modquad_ctrl.allocators import (
    ALLOCATION_METHODS,
    allocator_class,
    ALLOCATORS,
    DEFAULT_ALLOCATION,
)
from modquad_ctrl.fault_tolerant import FaultStatus, FaultTolerantAllocator, ModuleAvailability

PLUS = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])


@pytest.fixture(scope="module")
def plus():
    return FlightStructure(load_inventory("five_equal"), PLUS, 0.4)


def declared_methods() -> set[type]:
    """Every class defined in a modquad_ctrl module that declares what an allocation method does
    (a ``method`` name and whether it is ``bounded``).
    """
    found = set()
    for info in pkgutil.iter_modules(modquad_ctrl.__path__, "modquad_ctrl."):
        if info.name.endswith(("_node", ".conversions")):
            continue  # the ROS boundary defines no allocation method
        module = importlib.import_module(info.name)
        for _, value in inspect.getmembers(module, inspect.isclass):
            declares = isinstance(getattr(value, "method", None), str) and isinstance(
                getattr(value, "bounded", None), bool
            )
            if value.__module__ == module.__name__ and declares:
                found.add(value)
    return found


def test_every_declared_method_is_in_the_table_under_its_own_name():
    assert declared_methods() == set(ALLOCATORS.values())
    for name, cls in ALLOCATORS.items():
        assert cls.method == name and isinstance(cls.bounded, bool)
    assert ALLOCATION_METHODS == tuple(ALLOCATORS) and DEFAULT_ALLOCATION in ALLOCATORS
    with pytest.raises(AllocationError, match="allocation must be one of min_norm"):
        allocator_class("pinv")


@pytest.mark.parametrize("method", ALLOCATION_METHODS)
def test_each_method_keeps_the_contract(method, plus):
    allocator = ALLOCATORS[method](plus.positions)
    np.testing.assert_array_equal(allocator.matrix, allocation_matrix(plus.positions))
    assert allocator.n == plus.n
    hover = np.array([0.0, 0.0, plus.total_mass * GRAVITY, 0.0, 0.0, 0.0])
    result = allocator.allocate(hover, plus.max_thrusts)
    assert result.forces.shape == (plus.n, 3) and result.status is AllocationStatus.EXACT
    np.testing.assert_allclose(allocator.matrix @ result.forces.ravel(), hover, atol=1e-9)
    # far out of reach: a bounded method keeps every limit, an unbounded one W F = u
    demand = 40.0 * hover + np.array([0, 0, 0, 50.0, -30.0, 10.0])
    limits = np.full(plus.n, 10.0)
    result = allocator.allocate(demand, limits)
    norms = np.linalg.norm(result.forces, axis=1)
    if allocator.bounded:
        assert np.all(norms <= limits) and result.status is not AllocationStatus.EXACT
    else:
        assert norms.max() > 10.0
        np.testing.assert_allclose(allocator.matrix @ result.forces.ravel(), demand, atol=1e-9)
    np.testing.assert_allclose(result.error, demand - result.wrench, atol=1e-9)
    with pytest.raises(AllocationError, match="6 finite numbers"):
        allocator.allocate([0.0, 0.0, np.nan, 0.0, 0.0, 0.0], limits)
    with pytest.raises(UnderActuatedError, match="collinear"):
        ALLOCATORS[method](np.array([[-0.4, 0, 0], [0, 0, 0], [0.4, 0, 0]]))


@pytest.mark.parametrize("method", ALLOCATION_METHODS)
def test_the_fault_tolerant_wrapper_runs_each_method(method, plus):
    """Healthy and with a dead module: what the method gives on the usable set."""
    wrapper = FaultTolerantAllocator(plus.positions, plus.max_thrusts, method)
    wrench = np.array([1.0, -2.0, plus.total_mass * GRAVITY, 0.3, -0.2, 0.1])
    healthy = wrapper.allocate(wrench)
    direct = ALLOCATORS[method](plus.positions).allocate(wrench, plus.max_thrusts)
    np.testing.assert_allclose(healthy.forces, direct.forces, atol=1e-12)
    dead = ModuleAvailability(
        plus.max_thrusts * np.array([1, 0, 1, 1, 1]), np.array([0, 3, 0, 0, 0]), np.zeros((5, 3))
    )
    faulty = wrapper.allocate(wrench, dead)
    usable = dead.usable
    sub = ALLOCATORS[method](plus.positions[usable]).allocate(wrench, plus.max_thrusts[usable])
    np.testing.assert_allclose(faulty.forces[usable], sub.forces, atol=1e-12)
    np.testing.assert_array_equal(faulty.forces[~usable], 0.0)
    assert faulty.status is FaultStatus.OK
