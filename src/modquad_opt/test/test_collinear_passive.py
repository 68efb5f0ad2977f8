"""Collinearity of the actuated modules when passive ones (max_thrust 0) break connectivity.

The actuated subset of a layout with passive modules need not be connected, so it can lie on a
diagonal (or any other) line; every collinearity test must agree with the rank of W.
"""

import dataclasses

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from modquad_common.inventory import load_inventory
from modquad_common.structure import (
    allocation_matrix,
    FlightStructure,
    is_collinear,
    positions_from_cells,
)
from modquad_opt.model.fitness import (
    evaluate_cells,
    evaluate_positions,
    fitness_from_raw_sums,
    FitnessModel,
    hover_margins_cells,
)
from modquad_opt.model.moment_sums import raw_sums
from modquad_opt.reconfigure.docking import _Scorer

L = 0.3
DIAGONAL = np.array([[0, 0], [1, 0], [1, 1], [2, 1], [2, 2]])
PASSIVE = (1, 3)


def diagonal_case():
    modules = list(load_inventory("five_equal"))
    for k in PASSIVE:
        modules[k] = dataclasses.replace(modules[k], max_thrust=0.0)
    return tuple(modules)


def actuated_rank(cells, actuated):
    """Rank of W restricted to the actuated modules' columns (6 = over-actuated)."""
    positions = np.concatenate([L * np.asarray(cells, float), np.zeros((len(cells), 1))], 1)
    w = allocation_matrix(positions[actuated])
    return int(np.linalg.matrix_rank(w))


def test_diagonal_actuated_modules_are_collinear_everywhere():
    modules = diagonal_case()
    model = FitnessModel.from_modules(modules, L)
    assert actuated_rank(DIAGONAL, model.actuated) == 5
    assert is_collinear(DIAGONAL[model.actuated])
    assert not FlightStructure(modules, DIAGONAL, L).over_actuated
    assert evaluate_cells(DIAGONAL, model).fitness[0] == -np.inf
    assert (
        fitness_from_raw_sums(raw_sums(DIAGONAL, model.masses, model.actuated), model).fitness[0]
        == -np.inf
    )
    positions = FlightStructure(modules, DIAGONAL, L).positions
    assert evaluate_positions(positions[None], model).fitness[0] == -np.inf
    # The docking scorer calls such a step under-actuated instead of solving a singular system.
    placed = {m.id: tuple(c) for m, c in zip(modules, DIAGONAL.tolist(), strict=True)}
    scorer = _Scorer({m.id: m for m in modules}, L, 1.0, 1.0)
    assert scorer(placed) == (-np.inf, -np.inf, False)
    # A non-collinear control: the same layout with every module actuated.
    full = FitnessModel.from_modules(load_inventory("five_equal"), L)
    assert np.isfinite(evaluate_cells(DIAGONAL, full).fitness[0])
    assert np.isfinite(hover_margins_cells(DIAGONAL, full)[0])


cell_sets = st.lists(
    st.tuples(st.integers(-6, 6), st.integers(-6, 6)), min_size=1, max_size=9, unique=True
)


@settings(max_examples=300, deadline=None)
@given(cell_sets)
def test_is_collinear_matches_rank_of_w(cells):
    cells = np.array(cells, dtype=np.int64)
    everyone = np.ones(len(cells), dtype=bool)
    expected = actuated_rank(cells, everyone) < 6
    assert bool(is_collinear(cells)) == expected
    # Population form and the integer moment path give the same answer.
    assert bool(is_collinear(cells[None])[0]) == expected


@settings(max_examples=400, deadline=None)
@given(cell_sets.filter(lambda c: len(c) >= 3), st.data())
def test_fitness_paths_agree_with_rank_when_some_modules_are_passive(cells, data):
    cells = np.array(cells, dtype=np.int64)
    n = len(cells)
    passive = data.draw(st.sets(st.integers(0, n - 1), max_size=n - 1))
    # Heterogeneous masses move the mass centre off the actuated modules' centroid, and a far
    # translation makes the raw sums large: both exercise the fast float tests' exact fallbacks.
    masses = data.draw(st.lists(st.floats(1.0, 5.5), min_size=n, max_size=n))
    cells = cells + np.array(data.draw(st.tuples(*[st.sampled_from([0, 7, -40_000])] * 2)))
    modules = [
        dataclasses.replace(
            load_inventory("five_equal")[0],
            id=f"m{k}",
            mass=masses[k],
            max_thrust=0.0 if k in passive else 60.0,
        )
        for k in range(n)
    ]
    model = FitnessModel.from_modules(modules, L)
    collinear = actuated_rank(cells, model.actuated) < 6
    assert bool(np.isneginf(evaluate_cells(cells, model).fitness[0])) == collinear
    raw = fitness_from_raw_sums(raw_sums(cells, model.masses, model.actuated), model).fitness[0]
    assert bool(np.isneginf(raw)) == collinear
    positions = positions_from_cells(cells, model.masses, L)
    assert bool(np.isneginf(evaluate_positions(positions[None], model).fitness[0])) == collinear


@pytest.mark.parametrize("offset", [0, 1000])
def test_is_collinear_is_translation_invariant(offset):
    assert is_collinear(DIAGONAL[[0, 2, 4]] + offset)
    assert not is_collinear(DIAGONAL[[0, 1, 2]] + offset)


@pytest.mark.parametrize("length", [3, 60, 200])
def test_long_lines_and_near_lines_of_heterogeneous_modules(length):
    """A straight chain is collinear and one cell bent off it is not, at every size and offset
    (large raw sums take the exact integer fallback of the fast tests).
    """
    rng = np.random.default_rng(length)
    masses = rng.uniform(1.0, 5.5, length)
    modules = [
        dataclasses.replace(load_inventory("five_equal")[0], id=f"m{k}", mass=float(masses[k]))
        for k in range(length)
    ]
    model = FitnessModel.from_modules(modules, L)
    chain = np.stack([np.arange(length), np.zeros(length, dtype=np.int64)], axis=1)
    bent = chain.copy()
    bent[-1] = [length - 2, 1]
    for offset in (0, 1000, -123_456):
        layouts = np.stack([chain, bent]) + offset
        expected = [True, False]
        assert list(np.isneginf(evaluate_cells(layouts, model).fitness)) == expected
        sums = raw_sums(layouts, model.masses, model.actuated)
        assert list(np.isneginf(fitness_from_raw_sums(sums, model).fitness)) == expected
        positions = positions_from_cells(layouts, model.masses, L)
        assert list(np.isneginf(evaluate_positions(positions, model).fitness)) == expected
