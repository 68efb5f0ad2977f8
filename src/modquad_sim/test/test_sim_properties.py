"""Property tests over random structures and actuator states (hypothesis)."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np

from modquad_common.geometry import GRAVITY, module_forces
from modquad_common.module_model import random_inventory
from modquad_common.structure import FlightStructure, random_layout
from modquad_sim.dynamics import body_wrench, extended_wrenches, StructureBody, to_extended
from modquad_sim.simulation import hover_command


def random_structure(seed: int, n: int) -> FlightStructure:
    """A random connected layout grown cell by cell (independent of the optimizers)."""
    rng = np.random.default_rng(seed)
    cells = random_layout(n, rng)
    return FlightStructure(random_inventory(n, rng, 0.4), cells, 0.4)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(3, 40))
def test_fast_wrench_equals_the_independent_sum(seed, n):
    structure = random_structure(seed, n)
    body = StructureBody.from_structure(structure)
    rng = np.random.default_rng(seed + 1)
    u = np.column_stack([rng.uniform(-7, 7, n), rng.uniform(-7, 7, n), rng.uniform(0, 60, n)])
    forces = module_forces(u)
    expected = np.concatenate(
        [forces.sum(axis=0), np.cross(structure.positions, forces).sum(axis=0)]
    )
    scale = max(1.0, np.abs(expected).max())
    np.testing.assert_allclose(body_wrench(u, body), expected, atol=1e-11 * scale)
    np.testing.assert_allclose(
        extended_wrenches(to_extended(u)[None], body)[0], expected, atol=1e-11 * scale
    )


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(3, 40))
def test_hover_command_balances_weight_with_zero_torque(seed, n):
    structure = random_structure(seed, n)
    wrench = body_wrench(hover_command(structure), StructureBody.from_structure(structure))
    weight = structure.total_mass * GRAVITY
    np.testing.assert_allclose(wrench[:3], [0.0, 0.0, weight], rtol=1e-13, atol=1e-12 * weight)
    np.testing.assert_allclose(wrench[3:], 0.0, atol=1e-12 * weight)
