"""Exact enumeration baseline: polyomino counts (OEIS), symmetry cuts against an uncut brute force
over all fixed polyominoes x all n! assignments, the bulk per-shape form against evaluate_cells,
the hover constraint, errors and early stops.
"""

import itertools
import math

import numpy as np
import pytest

from modquad_common.inventory import load_inventory, Module
from modquad_common.module_model import module_inertia, random_inventory
from modquad_opt.errors import ExhaustiveTooLargeError, SettingsError
from modquad_opt.model import polyomino
from modquad_opt.model.fitness import evaluate_cells, FitnessModel, hover_margins_cells
from modquad_opt.search.exhaustive import (
    count_layouts,
    distinct_assignments,
    estimate_evaluations,
    ExhaustiveSettings,
    layout_cells,
    plan_exhaustive,
    run_exhaustive,
    shape_fitness,
    shape_hover_margins,
    xy_isotropic,
)
from modquad_opt.search.optimizer import Budget

A001168 = [1, 2, 6, 19, 63, 216, 760, 2725]  # fixed polyominoes, n = 1..8
A000105 = [1, 1, 2, 5, 12, 35, 108, 369]  # free polyominoes, n = 1..8


def brute_force(model, hover=False):
    """Max fitness over ALL fixed polyominoes x ALL n! assignments by evaluate_cells (no cuts)."""
    n = model.n
    perms = np.array(list(itertools.permutations(range(n))))  # module i -> cell perms[:, i]
    cells = np.concatenate([shape[perms] for shape in polyomino.fixed_polyominoes(n)])
    values = evaluate_cells(cells, model).fitness
    if hover:
        values = np.where(hover_margins_cells(cells, model) >= 0.0, values, -np.inf)
    return float(values.max()), cells, values


def non_isotropic(n, rng):
    """Modules with Jx != Jy (sum Jx != sum Jy): 90 degree rotations change the fitness."""
    mods = []
    for k in range(n):
        mass = float(rng.uniform(1.0, 5.5))
        jx, jy, jz = module_inertia(mass, 0.4)
        mods.append(
            Module(
                f"m{k}", mass, (jx * rng.uniform(0.3, 0.6), jy * rng.uniform(2.0, 4.0), jz), 60.0
            )
        )
    return tuple(mods)


def connected(cells):
    cells = {tuple(c) for c in cells}
    todo, seen = [next(iter(cells))], set()
    while todo:
        x, y = todo.pop()
        if (x, y) in seen:
            continue
        seen.add((x, y))
        todo += [c for c in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)) if c in cells]
    return seen == cells


# ---------------------------------------------------------------------------------------------
# Polyominoes


@pytest.mark.parametrize("n", range(1, 9))
def test_fixed_polyomino_counts_match_oeis(n):
    shapes = polyomino.fixed_polyominoes(n)
    assert shapes.shape == (A001168[n - 1], n, 2)
    # Distinct up to translation (normalised), connected, no repeated cell.
    assert len({tuple(map(tuple, s)) for s in shapes}) == shapes.shape[0]
    assert (shapes.min(axis=1) == 0).all()
    for s in shapes:
        assert len({tuple(c) for c in s}) == n and connected(s)


@pytest.mark.parametrize("n", range(1, 9))
def test_orbits_partition_fixed_polyominoes(n):
    fixed = {tuple(map(tuple, s)) for s in polyomino.fixed_polyominoes(n)}
    for order, group in ((4, polyomino.KLEIN), (8, polyomino.DIHEDRAL)):
        reps, sizes = polyomino.orbit_representatives(n, order)
        assert sizes.sum() == A001168[n - 1]
        covered = set()
        for rep, size in zip(reps, sizes, strict=True):
            orbit = {tuple(map(tuple, polyomino.transform(rep, g))) for g in group}
            assert len(orbit) == size and orbit <= fixed
            covered |= orbit
        assert covered == fixed
    assert len(polyomino.orbit_representatives(n, 8)[0]) == A000105[n - 1]


def test_polyomino_bad_size():
    with pytest.raises(ValueError, match="polyomino size"):
        polyomino.fixed_polyominoes(0)
    with pytest.raises(ValueError, match="group order"):
        polyomino.orbit_representatives(4, 2)


# ---------------------------------------------------------------------------------------------
# Assignments and counts


def test_distinct_assignments_are_the_multiset_permutations():
    labels = np.array([0, 1, 0, 2, 1, 0])
    assign = distinct_assignments(labels)
    assert assign.shape == (math.factorial(6) // (math.factorial(3) * math.factorial(2)), 6)
    assert all(sorted(row) == list(range(6)) for row in assign)
    patterns = {tuple(labels[row]) for row in assign}
    assert patterns == set(itertools.permutations(labels.tolist()))
    assert len(distinct_assignments(np.arange(5))) == 120
    assert len(distinct_assignments(np.zeros(5, dtype=int))) == 1


def test_counts():
    assert count_layouts(8) == 40320 * 2725
    model = FitnessModel.from_modules(random_inventory(6, np.random.default_rng(1), 0.4))
    plan = plan_exhaustive(model)
    assert plan.group_order == 8
    assert plan.layouts_evaluated == (35 - 1) * 720  # free hexominoes minus the straight one
    assert estimate_evaluations(model, ExhaustiveSettings()) == 35 * 720
    assert plan.layouts_represented == 720 * 216
    uncut = plan_exhaustive(model, ExhaustiveSettings(symmetry_cuts=False))
    assert uncut.layouts_evaluated == (216 - 2) * 720


# ---------------------------------------------------------------------------------------------
# Bulk per-shape form


def test_shape_fitness_and_margins_match_evaluate_cells():
    rng = np.random.default_rng(3)
    for inventory in (random_inventory(6, rng, 0.4), non_isotropic(6, rng)):
        model = FitnessModel.from_modules(inventory, lambda1=0.7, lambda2=1.3)
        assign = distinct_assignments(np.arange(6))[rng.choice(720, 50, replace=False)]
        for shape in polyomino.fixed_polyominoes(6)[rng.choice(216, 12, replace=False)]:
            cells = layout_cells(shape, assign)
            expected = evaluate_cells(cells + rng.integers(-5, 5, 2), model)  # any translation
            got = shape_fitness(shape, model.masses[assign], model)
            if np.isinf(expected.fitness).all():
                assert np.isneginf(got.fitness).all()
                continue
            np.testing.assert_allclose(got.fitness, expected.fitness, rtol=1e-12)
            np.testing.assert_allclose(got.condition, expected.condition, rtol=1e-12)
            np.testing.assert_allclose(got.sigma_min, expected.sigma_min, rtol=1e-12)
            margins = shape_hover_margins(
                shape, model.masses[assign], model.max_thrusts[assign], model
            )
            np.testing.assert_allclose(
                margins, hover_margins_cells(cells, model), rtol=1e-12, atol=1e-9
            )


# ---------------------------------------------------------------------------------------------
# Global optimum


def test_five_equal_plus_is_optimal_and_chain_is_minus_inf():
    model = FitnessModel.from_modules(load_inventory("five_equal"))
    chain = np.stack([np.arange(5), np.zeros(5, dtype=int)], axis=1)
    assert np.isneginf(evaluate_cells(chain, model).fitness[0])
    plus = {(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)}
    result = run_exhaustive(model)
    assert result.stopped_by == "complete"
    assert result.evaluations == 12 - 1  # equal modules: one assignment per free pentomino
    centre = result.cells[
        np.argsort(np.abs(result.cells - result.cells.mean(axis=0)).sum(axis=1))[0]
    ]
    assert {tuple(c) for c in result.cells - centre} == plus
    # The plus is the unique best shape of all 63 fixed pentominoes.
    values = evaluate_cells(polyomino.fixed_polyominoes(5), model).fitness
    best = polyomino.fixed_polyominoes(5)[np.argmax(values)]
    assert result.fitness == pytest.approx(values.max(), rel=1e-12)
    assert np.sum(values >= values.max() - 1e-9 * abs(values.max())) == 1
    assert {tuple(c) for c in best - best[2]} == plus


@pytest.mark.parametrize("n, seed", [(4, 0), (4, 1), (5, 2), (5, 3)])
def test_cut_optimum_equals_brute_force_isotropic(n, seed):
    model = FitnessModel.from_modules(random_inventory(n, np.random.default_rng(seed), 0.4))
    assert xy_isotropic(model)
    result = run_exhaustive(model, ExhaustiveSettings(), np.random.default_rng(0))
    best, _, _ = brute_force(model)
    assert result.stopped_by == "complete"
    assert result.fitness == pytest.approx(best, rel=1e-12)
    assert evaluate_cells(result.cells, model).fitness[0] == result.fitness
    assert result.evaluations == plan_exhaustive(model).layouts_evaluated
    assert result.evaluations * 4 < count_layouts(n)
    assert result.best_fitness_history[-1] == result.fitness
    assert np.all(np.diff(result.best_fitness_history) >= 0)


@pytest.mark.parametrize("n, seed", [(4, 5), (5, 6)])
def test_cut_optimum_equals_brute_force_non_isotropic(n, seed):
    model = FitnessModel.from_modules(non_isotropic(n, np.random.default_rng(seed)))
    assert not xy_isotropic(model)
    assert plan_exhaustive(model).group_order == 4
    best, cells, values = brute_force(model)
    # The inventory really breaks the 90 degree symmetry: rotating the optimum changes fitness.
    top = cells[np.argmax(values)]
    rotated = evaluate_cells(top @ np.array([[0, 1], [-1, 0]]), model).fitness[0]
    assert rotated < best * (1 + 1e-9)
    result = run_exhaustive(model)
    assert result.fitness == pytest.approx(best, rel=1e-12)


def test_rotation_cut_when_only_the_sums_are_isotropic():
    # Dyadic moments: the sums are exact, sum Jx == sum Jy although four modules have Jx != Jy.
    inertias = np.array(
        [
            [0.125, 0.375, 0.2],
            [0.375, 0.125, 0.2],
            [0.25, 0.5, 0.3],
            [0.5, 0.25, 0.3],
            [0.25, 0.25, 0.1],
        ]
    )
    model = FitnessModel(np.array([1.3, 4.1, 2.2, 5.0, 3.7]), inertias, np.full(5, 60.0))
    assert xy_isotropic(model) and np.sum(inertias[:, 0] != inertias[:, 1]) == 4
    assert plan_exhaustive(model).group_order == 8
    assert run_exhaustive(model).fitness == pytest.approx(brute_force(model)[0], rel=1e-12)


def test_equal_masses_cut_and_uncut_agree():
    masses = [2.0, 2.0, 3.5, 3.5, 1.2]
    mods = tuple(Module(f"m{k}", m, module_inertia(m, 0.4), 60.0) for k, m in enumerate(masses))
    model = FitnessModel.from_modules(mods)
    cut = run_exhaustive(model)
    assert cut.evaluations == 11 * 30  # 11 non-straight free pentominoes x 5!/(2! 2!)
    uncut = run_exhaustive(model, ExhaustiveSettings(symmetry_cuts=False))
    assert uncut.evaluations == 61 * 120
    assert cut.fitness == pytest.approx(uncut.fitness, rel=1e-12)
    assert cut.fitness == pytest.approx(brute_force(model)[0], rel=1e-12)


def hover_inventory():
    rng = np.random.default_rng(7)
    masses = rng.uniform(1.0, 5.5, 5).round(3)
    # Equal-mass pair with different max thrusts: interchangeable for fitness, not for hover.
    masses[3] = masses[1]
    thrusts = [42.0, 50.0, 42.0, 42.0, 50.0]
    return FitnessModel.from_modules(
        [
            Module(f"m{k}", float(m), module_inertia(float(m), 0.4), t)
            for k, (m, t) in enumerate(zip(masses, thrusts, strict=True))
        ]
    )


def test_hover_constrained_optimum_is_feasible_brute_force_max():
    model = hover_inventory()
    free = run_exhaustive(model)
    assert hover_margins_cells(free.cells, model)[0] < 0  # the constraint binds
    result = run_exhaustive(model, ExhaustiveSettings(hover_constraint=True))
    assert hover_margins_cells(result.cells, model)[0] >= 0
    best, _, _ = brute_force(model, hover=True)
    assert np.isfinite(best) and best < free.fitness
    assert result.fitness == pytest.approx(best, rel=1e-12)


def test_hover_infeasible_everywhere_gives_minus_inf():
    masses = np.full(4, 5.0)
    model = FitnessModel(masses, np.tile(module_inertia(5.0, 0.4), (4, 1)), np.full(4, 40.0))
    result = run_exhaustive(model, ExhaustiveSettings(hover_constraint=True))  # needs 49 N each
    assert np.isneginf(result.fitness) and result.stopped_by == "complete"


# ---------------------------------------------------------------------------------------------
# Limits and early stops


def test_too_large_raises_with_estimate():
    model = FitnessModel.from_modules(random_inventory(11, np.random.default_rng(0), 0.4))
    with pytest.raises(ExhaustiveTooLargeError, match=r"n = 11 .*max_modules = 10.*layouts"):
        run_exhaustive(model)
    with pytest.raises(ExhaustiveTooLargeError, match="max_modules = 4"):
        run_exhaustive(
            FitnessModel.from_modules(load_inventory("five_equal")),
            ExhaustiveSettings(max_modules=4),
        )


@pytest.mark.parametrize("bad", [0, 13, 2.5, True])
def test_bad_settings(bad):
    with pytest.raises(SettingsError, match="max_modules"):
        ExhaustiveSettings(max_modules=bad)
    with pytest.raises(SettingsError, match="hover_constraint"):
        ExhaustiveSettings(hover_constraint=1)


def test_cancel_returns_best_so_far():
    model = FitnessModel.from_modules(random_inventory(6, np.random.default_rng(4), 0.4))
    calls = []

    def stop():
        calls.append(1)
        return len(calls) >= 3

    seen = []
    result = run_exhaustive(model, budget=Budget(should_stop=stop), progress=seen.append)
    full = run_exhaustive(model)
    assert result.stopped_by == "cancelled"
    assert result.evaluations == 3 * 720 < full.evaluations
    assert result.generations == 3 and len(result.best_fitness_history) == 3
    assert result.fitness <= full.fitness
    assert result.fitness == pytest.approx(
        evaluate_cells(result.cells, model).fitness[0], rel=1e-12
    )
    assert [p.generation for p in seen] == [1, 2, 3]
    timed = run_exhaustive(model, budget=Budget(time_limit=1e-9))
    assert timed.stopped_by == "time_limit" and timed.evaluations == 720


def test_tiny_inventories_are_collinear():
    model = FitnessModel(np.array([1.0, 2.0]), np.full((2, 3), 0.1), np.full(2, 60.0))
    result = run_exhaustive(model)
    assert np.isneginf(result.fitness) and result.evaluations == 0
