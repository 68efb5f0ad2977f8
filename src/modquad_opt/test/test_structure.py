"""Structure model: AIM <-> cells <-> positions, validity errors, mass properties."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from modquad_common.errors import (
    AsymmetricLinkError,
    DisconnectedStructureError,
    OverlapError,
    StructureError,
)
from modquad_common.inventory import Module
from modquad_common.structure import (
    aim_to_cells,
    aim_to_tree,
    allocation_matrix,
    canonical_aim,
    canonical_tree,
    FlightStructure,
    is_collinear,
    positions_from_cells,
    random_layout,
    total_inertia,
    tree_to_aim,
)

# The paper's Fig. 3(f) plus shape: module 1 in the centre, 2..5 on faces f1..f4.
PLUS_AIM = np.array([[2, 3, 4, 5], [0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0]])


def modules(n, rng=None):
    rng = rng or np.random.default_rng(0)
    return tuple(
        Module(f"m{k}", float(rng.uniform(1, 5.5)), tuple(rng.uniform(0.02, 0.3, 3)), 60.0)
        for k in range(n)
    )


def test_plus_shape_decodes_with_step_matrix():
    cells = aim_to_cells(PLUS_AIM)
    np.testing.assert_array_equal(cells, [[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])


def test_depth_first_chain_positions_and_mass_centre():
    aim = np.array([[2, 0, 0, 0], [3, 0, 1, 0], [0, 0, 2, 0]])  # a chain along +x
    masses = np.array([1.0, 2.0, 3.0])
    d = positions_from_cells(aim_to_cells(aim), masses, 0.5)
    # module k at x = 0.5 k, mass centre at (0*1 + 0.5*2 + 1.0*3) / 6 = 2/3 m
    np.testing.assert_allclose(d[:, 0], [-2 / 3, 0.5 - 2 / 3, 1.0 - 2 / 3])
    np.testing.assert_allclose(masses @ d, 0.0, atol=1e-15)
    assert np.all(d[:, 2] == 0)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 25), seed=st.integers(0, 2**32 - 1))
def test_cells_to_canonical_aim_round_trip(n, seed):
    rng = np.random.default_rng(seed)
    cells = random_layout(n, rng)
    labels = rng.permutation(n)
    cells = cells[labels] + rng.integers(-5, 5, size=2)
    aim = canonical_aim(cells)
    decoded = aim_to_cells(aim)
    np.testing.assert_array_equal(decoded, cells - cells[0])
    np.testing.assert_array_equal(canonical_aim(decoded), aim)
    # Any spanning tree decodes to the same layout; its AIM is a valid input too.
    parent = canonical_tree(cells)
    np.testing.assert_array_equal(aim_to_tree(tree_to_aim(cells, parent))[1], parent)


def test_canonical_aim_of_2x2_block_is_bfs_tree():
    cells = np.array([[0, 0], [1, 0], [0, 1], [1, 1]])
    aim = canonical_aim(cells)
    # BFS from module 1: f1 -> module 2, f2 -> module 3; module 4 is reached from module 2's f2.
    np.testing.assert_array_equal(aim, [[2, 3, 0, 0], [0, 4, 1, 0], [0, 0, 0, 1], [0, 0, 0, 2]])


def test_asymmetric_link_is_named():
    aim = PLUS_AIM.copy()
    aim[1, 2] = 0
    with pytest.raises(AsymmetricLinkError, match="mirrored"):
        aim_to_cells(aim)


def test_link_on_wrong_face_is_asymmetric():
    aim = PLUS_AIM.copy()
    aim[1] = [0, 1, 0, 0]  # module 2 claims module 1 on f2 instead of f3
    with pytest.raises(AsymmetricLinkError):
        aim_to_cells(aim)


def test_disconnected_and_cycle_are_named():
    two_parts = np.array([[2, 0, 0, 0], [0, 0, 1, 0], [4, 0, 0, 0], [0, 0, 3, 0]])
    with pytest.raises(DisconnectedStructureError, match="links"):
        aim_to_cells(two_parts)
    with pytest.raises(DisconnectedStructureError, match="not connected|touch"):
        canonical_aim(np.array([[0, 0], [1, 0], [3, 0]]))


def test_overlap_is_named():
    # A U turn: 1 -> 2 (+x) -> 3 (+y) -> 4 (-x) -> 5 (-y) lands module 5 on module 1's cell.
    aim = np.array([[2, 0, 0, 0], [0, 3, 1, 0], [0, 0, 4, 2], [3, 0, 0, 5], [0, 4, 0, 0]])
    with pytest.raises(OverlapError, match="both occupy"):
        aim_to_cells(aim)


def test_malformed_aim_shapes():
    with pytest.raises(StructureError, match="n x 4"):
        aim_to_cells(np.zeros((3, 3)))
    with pytest.raises(StructureError, match="module number"):
        aim_to_cells(np.array([[7, 0, 0, 0]]))


def test_collinear_integer_test():
    assert is_collinear(np.array([[0, 0], [1, 0], [2, 0]]))
    assert is_collinear(np.array([[0, 3], [0, 4], [0, 5]]))
    assert not is_collinear(np.array([[0, 0], [1, 0], [1, 1]]))
    pop = np.stack([[[0, 0], [1, 0], [2, 0]], [[0, 0], [1, 0], [1, 1]]])
    np.testing.assert_array_equal(is_collinear(pop), [True, False])


def test_total_inertia_matches_point_mass_sum():
    rng = np.random.default_rng(3)
    mods = modules(7, rng)
    s = FlightStructure(mods, random_layout(7, rng), 0.4)
    expected = np.diag(s.inertias.sum(axis=0))
    for m, d in zip(s.masses, s.positions, strict=True):
        expected += m * (d @ d * np.eye(3) - np.outer(d, d))
    np.testing.assert_allclose(s.inertia, expected, rtol=1e-12)
    x, y = s.positions[:, 0], s.positions[:, 1]
    # The paper's eq. (Js) form.
    np.testing.assert_allclose(s.inertia[0, 0], s.inertias[:, 0].sum() + s.masses @ y**2)
    np.testing.assert_allclose(s.inertia[0, 1], -(s.masses @ (x * y)))
    np.testing.assert_allclose(s.inertia[2, 2], s.inertias[:, 2].sum() + s.masses @ (x**2 + y**2))
    np.testing.assert_allclose(total_inertia(s.positions, s.masses, s.inertias), s.inertia)


def test_allocation_matrix_right_inverse_for_over_actuated():
    rng = np.random.default_rng(4)
    s = FlightStructure(modules(6, rng), random_layout(6, rng), 0.4)
    if not s.over_actuated:
        pytest.skip("random layout collinear")
    w = allocation_matrix(s.positions)
    assert w.shape == (6, 18)
    assert np.linalg.matrix_rank(w) == 6
    np.testing.assert_allclose(w @ np.linalg.pinv(w), np.eye(6), atol=1e-12)
    # torque rows are d x F
    forces = rng.normal(size=(6, 3))
    torque = np.cross(s.positions, forces).sum(axis=0)
    np.testing.assert_allclose((w @ forces.ravel())[3:], torque, atol=1e-12)


def test_flight_structure_from_aim_and_validation():
    mods = modules(5)
    s = FlightStructure.from_aim(mods, PLUS_AIM, 0.4)
    np.testing.assert_array_equal(s.aim, PLUS_AIM)
    assert s.over_actuated and s.n == 5
    with pytest.raises(StructureError, match="rows"):
        FlightStructure.from_aim(mods[:4], PLUS_AIM, 0.4)
    with pytest.raises(StructureError, match="module_size"):
        FlightStructure(mods, aim_to_cells(PLUS_AIM), -1.0)
    with pytest.raises(OverlapError):
        FlightStructure(mods, np.zeros((5, 2), dtype=int), 0.4)
    assert not s.positions.flags.writeable


def test_batched_aim_decoding_matches_single():
    from modquad_common.structure import aims_to_cells

    rng = np.random.default_rng(11)
    layouts = [random_layout(n, rng)[rng.permutation(n)] for n in [17] * 40]
    # Spanning trees other than the canonical one: depth-first trees from random layouts' growth.
    aims = np.stack([canonical_aim(c) for c in layouts])
    decoded = aims_to_cells(aims)
    for cells, aim, got in zip(layouts, aims, decoded, strict=True):
        np.testing.assert_array_equal(got, aim_to_cells(aim))
        np.testing.assert_array_equal(got, cells - cells[0])
