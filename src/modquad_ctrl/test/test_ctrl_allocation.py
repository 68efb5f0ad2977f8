"""Allocation (minimum-norm force decomposition) and module inverse kinematics."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from modquad_common.geometry import GRAVITY, module_forces
from modquad_common.inventory import load_inventory
from modquad_common.module_model import random_inventory
from modquad_common.structure import FlightStructure, random_layout
from modquad_ctrl.allocation import (
    AllocationError,
    inverse_kinematics,
    MinNormAllocator,
    UnderActuatedError,
)

PLUS = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])
LINE = np.array([[0, 0], [1, 0], [2, 0], [3, 0], [4, 0]])


@settings(max_examples=30, deadline=None)
@given(st.integers(3, 12), st.integers(0, 2**32 - 1))
def test_w_pinv_w_is_identity_for_full_rank(n, seed):
    rng = np.random.default_rng(seed)
    cells = random_layout(n, rng)
    modules = random_inventory(n, rng, 0.4)
    structure = FlightStructure(modules, cells, 0.4)
    if not structure.over_actuated:
        with pytest.raises(UnderActuatedError):
            MinNormAllocator.from_structure(structure)
        return
    allocator = MinNormAllocator.from_structure(structure)
    np.testing.assert_allclose(allocator.matrix @ allocator.pseudo_inverse, np.eye(6), atol=1e-9)
    wrench = rng.normal(size=6)
    forces = allocator.forces(wrench)
    np.testing.assert_allclose(allocator.matrix @ forces.ravel(), wrench, atol=1e-9)
    # minimum norm: adding any null-space direction of W makes the forces larger
    null = np.linalg.svd(allocator.matrix)[2][6:]
    other = forces.ravel() + null.T @ rng.normal(size=null.shape[0])
    assert np.sum(other**2) >= np.sum(forces**2) - 1e-9


def test_hover_allocation_sums_to_weight():
    modules = load_inventory("five_equal")
    structure = FlightStructure(modules, PLUS, 0.4)
    weight = structure.total_mass * GRAVITY
    forces = MinNormAllocator.from_structure(structure).forces([0, 0, weight, 0, 0, 0])
    assert forces[:, 2].sum() == pytest.approx(weight)
    np.testing.assert_allclose(forces[:, :2], 0.0, atol=1e-12)
    # equal modules around the mass centre: equal shares (the minimum-norm answer)
    np.testing.assert_allclose(forces[:, 2], weight / 5)


def test_collinear_structure_is_under_actuated():
    structure = FlightStructure(load_inventory("five_equal"), LINE, 0.4)
    with pytest.raises(UnderActuatedError, match="rank 5 < 6.*collinear"):
        MinNormAllocator.from_structure(structure)


def test_bad_wrench_raises():
    allocator = MinNormAllocator.from_structure(
        FlightStructure(load_inventory("five_equal"), PLUS, 0.4)
    )
    with pytest.raises(AllocationError, match="6 finite"):
        allocator.forces([0, 0, 1, 0, 0, np.nan])
    with pytest.raises(AllocationError, match="6 finite"):
        allocator.forces([0, 0, 1])


@settings(max_examples=200, deadline=None)
@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(0.01, 100.0))
def test_inverse_kinematics_round_trip(tilt, twist, thrust):
    force = module_forces([tilt, twist, thrust])
    expected = (
        np.array([np.sin(twist), -np.sin(tilt) * np.cos(twist), np.cos(tilt) * np.cos(twist)])
        * thrust
    )
    np.testing.assert_allclose(force, expected, atol=1e-12)
    command = inverse_kinematics(force[None])[0]
    np.testing.assert_allclose(command, [tilt, twist, thrust], rtol=1e-7, atol=1e-7)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-50, 50), min_size=3, max_size=3).filter(lambda f: np.linalg.norm(f) > 1e-3)
)
def test_forward_of_inverse_is_identity(force):
    force = np.array([force])
    np.testing.assert_allclose(module_forces(inverse_kinematics(force)), force, atol=1e-9)


def test_zero_thrust_keeps_previous_angles():
    previous = np.array([[0.2, -0.1, 5.0], [0.4, 0.3, 1.0]])
    command = inverse_kinematics(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]]), previous)
    np.testing.assert_allclose(command, [[0.2, -0.1, 0.0], [0.0, 0.0, 2.0]])
    np.testing.assert_allclose(inverse_kinematics(np.zeros((1, 3))), [[0.0, 0.0, 0.0]])
