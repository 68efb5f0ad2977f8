"""Tests of the GA's tree operators: serial chains and the crossover of Alg. 3.

The batched crossover is checked against an exact oracle: for a small tree every (r, L, R)
attempt is enumerated with the literal per-chromosome Alg. 3 (``crossover_given``), which gives
the exact distribution of accepted children; samples of both the batched and the reference
implementation must match it, and a subtly wrong variant (retrying L and R but keeping r) must
be rejected by the same test, so the test has power.
"""

from __future__ import annotations

from collections import Counter

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from scipy import stats

from modquad_common.errors import StructureError
from modquad_common.structure import aim_to_tree, canonical_tree, is_collinear, tree_to_aim
from modquad_opt.search.tree_ops import (
    chain_population,
    crossover_batch,
    crossover_children,
    crossover_given,
    crossover_reference,
    dfs_tree_search,
    link_faces,
    subtree_mask,
)


def _evolved(n: int, size: int, steps: int, seed: int):
    """A population of size trees of n modules: chains after `steps` crossovers."""
    rng = np.random.default_rng(seed)
    cells, parent = chain_population(n, size, rng)
    for _ in range(steps):
        cells, parent = crossover_batch(cells, parent, rng)
    return cells, parent, rng


def _assert_valid_tree(cells: np.ndarray, parent: np.ndarray) -> None:
    n = cells.shape[0]
    assert parent[0] == -1 and np.all(parent[1:] >= 0)
    assert tuple(cells[0]) == (0, 0)
    assert len({tuple(c) for c in cells}) == n  # no overlap
    aim = tree_to_aim(cells, parent)
    # Every module 1..n is linked into one tree (the module multiset is preserved).
    assert sorted(set(aim[aim > 0].tolist())) == list(range(1, n + 1))
    back_cells, back_parent = aim_to_tree(aim)
    np.testing.assert_array_equal(back_cells, cells - cells[0])
    np.testing.assert_array_equal(back_parent, parent)


# ---------------------------------------------------------------------------------------------
# Initialisation


def test_chain_population_is_random_straight_paths_rooted_at_module_1():
    rng = np.random.default_rng(3)
    cells, parent = chain_population(7, 200, rng)
    assert cells.shape == (200, 7, 2) and parent.shape == (200, 7)
    assert np.all(is_collinear(cells))
    assert np.all(cells[..., 1] == 0)
    for b in range(200):
        xs = sorted(cells[b, :, 0].tolist())
        assert xs == list(range(xs[0], xs[0] + 7))  # a straight line, one module per cell
        _assert_valid_tree(cells[b], parent[b])
    # The order along the line is a uniform permutation: module 1 is at each of the 7 slots
    # with probability 1/7.
    slot_of_root = -cells[:, :, 0].min(axis=1)
    counts = np.bincount(slot_of_root, minlength=7)
    assert stats.chisquare(counts).pvalue > 1e-3


# ---------------------------------------------------------------------------------------------
# Crossover: closed-form example


def test_crossover_given_turns_the_right_tree_a_quarter_turn():
    # Chain 1-2-3 along +x. Cut r = 3, L = face f2 (+y) of module 2, R = face f3 (-x) of
    # module 3 (the freed cut face): one quarter turn puts f3 on f4, opposite f2, so module 3
    # moves to (1, 1).
    aim = np.array([[2, 0, 0, 0], [3, 0, 1, 0], [0, 0, 2, 0]])
    child = crossover_given(aim, 2, (1, 1), (2, 2))
    np.testing.assert_array_equal(child, [[2, 0, 0, 0], [0, 3, 1, 0], [0, 0, 0, 2]])
    cells, _ = aim_to_tree(child)
    np.testing.assert_array_equal(cells, [[0, 0], [1, 0], [1, 1]])
    # Docking module 3 back on its old faces reproduces the parent.
    np.testing.assert_array_equal(crossover_given(aim, 2, (1, 0), (2, 2)), aim)
    # Module 3 on f3 of module 1 with R = f1 of 3: two quarter turns, onto the free (-1, 0).
    cells, _ = aim_to_tree(crossover_given(aim, 2, (0, 2), (2, 0)))
    np.testing.assert_array_equal(cells, [[0, 0], [1, 0], [-1, 0]])


def test_crossover_given_on_a_bent_chain():
    # Path 1(0,0) - 2(1,0) - 3(1,1) - 4(0,1). Cut r = 3: the right tree is {3, 4}; the cut link
    # uses f2 of module 2 and f4 of module 3.
    aim = tree_to_aim(np.array([[0, 0], [1, 0], [1, 1], [0, 1]]), np.array([-1, 0, 1, 2]))
    lf, rf, df, right = dfs_tree_search(aim, 2)
    assert right == [2, 3]
    assert set(df) == {(1, 1), (2, 3)}
    assert (0, 0) not in lf and (1, 2) not in lf  # the link 1-2 stays
    assert (2, 3) in rf and (1, 1) in lf  # the cut faces are free again
    # L = f2 of module 1, R = f4 of module 3: k = 0, a pure shift by (-1, 0).
    cells, _ = aim_to_tree(crossover_given(aim, 2, (0, 1), (2, 3)))
    np.testing.assert_array_equal(cells, [[0, 0], [1, 0], [0, 1], [-1, 1]])
    # L = f4 of module 2, R = f3 of module 4: k = (3 + 2 - 2) % 4 = 3 quarter turns (i.e. one
    # clockwise), so 4 lands on (1, -1) and 3, at +x of 4 before, goes to -y of 4: (1, -2).
    cells, _ = aim_to_tree(crossover_given(aim, 2, (1, 3), (3, 2)))
    np.testing.assert_array_equal(cells, [[0, 0], [1, 0], [1, -2], [1, -1]])


def test_crossover_given_rejects_overlap():
    # Path 1(0,0) - 2(1,0) - 3(1,1) - 4(0,1) - 5(-1,1). Cutting r = 5 and docking it on f2 of
    # module 1 would put it on (0, 1), where module 4 is: a free AIM face next to a non-tree
    # neighbour, infeasible.
    aim = tree_to_aim(
        np.array([[0, 0], [1, 0], [1, 1], [0, 1], [-1, 1]]), np.array([-1, 0, 1, 2, 3])
    )
    lf, _, _, _ = dfs_tree_search(aim, 4)
    assert (0, 1) in lf  # AIM-free although module 4 touches it
    assert crossover_given(aim, 4, (0, 1), (4, 3)) is None


# ---------------------------------------------------------------------------------------------
# Crossover: property tests (batched and reference)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(2, 12), steps=st.integers(0, 8), seed=st.integers(0, 2**32 - 1))
def test_batched_children_are_valid_trees(n, steps, seed):
    cells, parent, rng = _evolved(n, 16, steps, seed)
    which = rng.integers(0, 16, size=64)
    shifted = cells + rng.integers(-50, 50, size=(16, 1, 2))  # sources may be translated
    kids, kid_parent = crossover_children(shifted, parent, which, rng)
    assert kids.shape == (64, n, 2) and kid_parent.shape == (64, n)
    for b in range(64):
        _assert_valid_tree(kids[b], kid_parent[b])


@settings(max_examples=25, deadline=None)
@given(n=st.integers(3, 10), steps=st.integers(0, 6), seed=st.integers(0, 2**32 - 1))
def test_reference_children_are_valid_trees(n, steps, seed):
    cells, parent, rng = _evolved(n, 1, steps, seed)
    aim = tree_to_aim(cells[0], parent[0])
    for _ in range(5):
        child = crossover_reference(aim, rng)
        child_cells, child_parent = aim_to_tree(child)  # raises on overlap / broken links
        _assert_valid_tree(child_cells, child_parent)


@settings(max_examples=25, deadline=None)
@given(n=st.integers(3, 12), steps=st.integers(0, 6), seed=st.integers(0, 2**32 - 1))
def test_subtree_mask_matches_a_walk_up_the_tree(n, steps, seed):
    _, parent, rng = _evolved(n, 4, steps, seed)
    r = rng.integers(1, n, size=4)
    mask = subtree_mask(parent, r)
    for b in range(4):
        for i in range(n):
            j, below = i, False
            while j >= 0:
                below |= j == r[b]
                j = parent[b, j]
            assert mask[b, i] == below


def test_link_faces_are_the_steps_from_the_parent():
    cells, parent, _ = _evolved(9, 8, 4, 5)
    face = link_faces(cells, parent)
    steps = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]])
    for b in range(8):
        assert face[b, 0] == -1
        for i in range(1, 9):
            np.testing.assert_array_equal(cells[b, i] - cells[b, parent[b, i]], steps[face[b, i]])


def test_crossover_input_errors():
    rng = np.random.default_rng(0)
    cells, parent = chain_population(4, 2, rng)
    with pytest.raises(StructureError, match="at least 2 modules"):
        crossover_batch(cells[:, :1], parent[:, :1], rng)
    with pytest.raises(StructureError, match="source indices"):
        crossover_children(cells, parent, [0, 2], rng)
    with pytest.raises(StructureError, match=r"cells \(S, n, 2\)"):
        crossover_children(cells[0], parent[0], [0], rng)


# ---------------------------------------------------------------------------------------------
# Crossover: exact distribution


def _exact_child_distribution(aim: np.ndarray, retry_whole: bool = True) -> dict[bytes, float]:
    """Exact law of an accepted child. ``retry_whole`` is Alg. 3 (new r, L, R on rejection);
    False is the wrong variant that keeps r and redraws only L and R.
    """
    n = aim.shape[0]
    per_r = []
    for r in range(1, n):
        lf, rf, _, _ = dfs_tree_search(aim, r)
        weight = 1.0 / (len(lf) * len(rf))
        outcomes = Counter()
        for left in lf:
            for right in rf:
                child = crossover_given(aim, r, left, right)
                if child is not None:
                    outcomes[child.tobytes()] += weight
        per_r.append(outcomes)
    law = Counter()
    if retry_whole:
        for outcomes in per_r:
            law.update(outcomes)
    else:
        for outcomes in per_r:
            accept = sum(outcomes.values())
            law.update({key: p / accept for key, p in outcomes.items()})
    total = sum(law.values())
    return {key: p / total for key, p in law.items()}


def _chi2_pvalue(samples: Counter, law: dict[bytes, float]) -> float:
    keys = sorted(law)
    observed = np.array([samples.get(k, 0) for k in keys], dtype=float)
    expected = np.array([law[k] for k in keys]) * observed.sum()
    return float(stats.chisquare(observed, expected).pvalue)


# A compact 6-module layout (a 2x3 block's breadth-first tree): many attempts clash, and how
# many depends on the cut r, so whole-attempt retries and per-r retries differ in law.
_BLOCK = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [2, 1], [2, 0]])


def test_batched_and_reference_crossover_follow_the_exact_law_of_alg3():
    parent = canonical_tree(_BLOCK)
    aim = tree_to_aim(_BLOCK, parent)
    law = _exact_child_distribution(aim)
    wrong = _exact_child_distribution(aim, retry_whole=False)
    assert len(law) > 30
    # The wrong variant really is a different law (total variation distance).
    assert 0.5 * sum(abs(law[k] - wrong[k]) for k in law) > 0.02

    rng = np.random.default_rng(20261213)
    count = 40_000
    kids, kid_parent = crossover_children(
        _BLOCK[None], parent[None], np.zeros(count, dtype=np.int64), rng
    )
    # Key children by their AIM; decode each possible child once rather than encode 40k.
    by_tree = {}
    for key in law:
        tree_cells, tree_parent = aim_to_tree(np.frombuffer(key, dtype=np.int64).reshape(-1, 4))
        by_tree[np.concatenate([tree_cells.ravel(), tree_parent]).tobytes()] = key
    rows = np.concatenate([kids.reshape(count, -1), kid_parent], axis=1)
    batched = Counter(by_tree.get(row.tobytes(), b"outside") for row in rows)
    reference = Counter(crossover_reference(aim, rng).tobytes() for _ in range(4000))
    # Same support: every child either makes is a possible Alg. 3 child, and all appear.
    assert set(batched) == set(law)
    assert set(reference) <= set(law)
    assert _chi2_pvalue(batched, law) > 1e-3
    assert _chi2_pvalue(reference, law) > 1e-3
    # The same test rejects the batched samples under the wrong law: it has power.
    assert _chi2_pvalue(batched, wrong) < 1e-6


@settings(max_examples=12, deadline=None)
@given(n=st.integers(3, 6), steps=st.integers(0, 5), seed=st.integers(0, 2**32 - 1))
def test_batched_children_are_alg3_children_of_their_source(n, steps, seed):
    # On random small trees every batched child is one of the children Alg. 3 can make.
    cells, parent, rng = _evolved(n, 1, steps, seed)
    possible = set(_exact_child_distribution(tree_to_aim(cells[0], parent[0])))
    kids, kid_parent = crossover_children(cells, parent, np.zeros(200, dtype=np.int64), rng)
    for b in range(200):
        assert tree_to_aim(kids[b], kid_parent[b]).tobytes() in possible
