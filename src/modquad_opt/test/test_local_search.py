"""Tests of the default optimizer (iterated local search), against brute force for small n."""

from __future__ import annotations

import itertools

import numpy as np
from polyomino_reference import fixed_polyominoes
import pytest

from modquad_common.errors import ModquadError
from modquad_common.inventory import load_inventory
from modquad_common.module_model import random_inventory
from modquad_common.structure import canonical_aim, check_no_overlap
from modquad_opt.errors import InfeasibleHoverError, SettingsError
from modquad_opt.model.compact_layouts import compact_layout
from modquad_opt.model.fitness import (
    evaluate_cells,
    fitness_from_raw_sums,
    FitnessModel,
    hover_margins_cells,
    hover_thrusts_cells,
)
from modquad_opt.model.moment_sums import margins_from_sums
from modquad_opt.search.iterated_local_search import LocalSearchSettings, run_iterated_local_search
from modquad_opt.search.layout_neighbourhoods import LayoutState
from modquad_opt.search.optimizer import Budget

OFF = LocalSearchSettings(hover_constraint=False)


def all_layouts(n: int) -> np.ndarray:
    """Every layout of n distinguishable modules, (P, n, 2): each shape times each assignment."""
    perms = np.array(list(itertools.permutations(range(n))))
    return np.concatenate([shape[perms] for shape in fixed_polyominoes(n)])


def small_model(n: int, seed: int, **kwargs) -> FitnessModel:
    modules = random_inventory(n, np.random.default_rng(seed), 0.4)
    return FitnessModel.from_modules(modules, **kwargs)


def test_polyomino_enumerator_counts():
    # OEIS A001168: fixed polyominoes 1, 2, 6, 19, 63, 216.
    assert [len(fixed_polyominoes(n)) for n in range(1, 7)] == [1, 2, 6, 19, 63, 216]


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_result_is_valid_layout_with_consistent_fitness(case):
    model = FitnessModel.from_modules(load_inventory(case))
    result = run_iterated_local_search(
        model, LocalSearchSettings(max_stall_descents=3), np.random.default_rng(1)
    )
    check_no_overlap(result.cells)
    canonical_aim(result.cells)  # raises if not edge-connected
    assert result.cells.shape == (model.n, 2)
    assert result.fitness == pytest.approx(
        evaluate_cells(result.cells, model).fitness[0], rel=1e-12
    )
    assert np.isfinite(result.fitness)
    assert len(result.best_fitness_history) == result.generations + 1
    assert len(result.best_cells_history) == len(result.best_fitness_history)
    assert np.all(np.diff(result.best_fitness_history) >= 0)  # best so far never drops
    assert result.best_fitness_history[-1] == result.fitness
    # Never worse than its start: the compact layout it begins from.
    assert result.fitness >= result.best_fitness_history[0]
    assert result.fitness >= evaluate_cells(compact_layout(model.masses), model).fitness[0]
    assert result.stopped_by == "converged"


def test_deterministic_per_seed():
    model = FitnessModel.from_modules(load_inventory("case1"))
    settings = LocalSearchSettings(max_stall_descents=5)
    a = run_iterated_local_search(model, settings, np.random.default_rng(7))
    b = run_iterated_local_search(model, settings, np.random.default_rng(7))
    assert np.array_equal(a.cells, b.cells)
    assert a.fitness == b.fitness
    assert a.best_fitness_history == b.best_fitness_history
    assert a.evaluations == b.evaluations


def test_five_equal_gives_plus_shape():
    model = FitnessModel.from_modules(load_inventory("five_equal"))
    result = run_iterated_local_search(model, LocalSearchSettings(), np.random.default_rng(0))
    cells = result.cells
    # A plus: one module with four neighbours, the others with exactly one.
    degree = (np.abs(cells[:, None, :] - cells[None, :, :]).sum(axis=2) == 1).sum(axis=1)
    assert sorted(degree.tolist()) == [1, 1, 1, 1, 4]
    best = evaluate_cells(all_layouts(5), model).fitness.max()
    assert result.fitness == pytest.approx(best, rel=1e-12)


def test_matches_brute_force_optimum_for_small_heterogeneous_n():
    """Reaches the global optimum on every one of 12 random inventories (n = 4, 5, 6; 4 each)."""
    misses = []
    for n in (4, 5, 6):
        layouts = all_layouts(n)
        for seed in range(4):
            model = small_model(n, 100 * n + seed)
            best = evaluate_cells(layouts, model).fitness.max()
            result = run_iterated_local_search(model, OFF, np.random.default_rng(seed))
            assert result.fitness <= best * (1 - 1e-12)  # fitness < 0: no layout beats the optimum
            if result.fitness < best - 1e-9 * abs(best):
                misses.append((n, seed, result.fitness, best))
    assert not misses


@pytest.mark.parametrize("n, hover", [(7, False), (6, True)])
def test_matches_exhaustive_baseline(n, hover):
    """Global optimum of the exact baseline (exhaustive.py) on 3 random inventories each.

    With max thrusts only 15 % above the mean hover load the feasible layouts form islands; on
    this setting the default settings miss the constrained optimum now and then (figures:
    ``benchmarks/bench_default.py --small-n``), so the constrained check uses n = 6.
    """
    from modquad_opt.search.exhaustive import ExhaustiveSettings, run_exhaustive

    for seed in range(3):
        base = small_model(n, 700 + seed)
        # Max thrusts near the hover load so that the constraint binds for some layouts.
        limits = np.full(n, 1.15 * base.total_mass * 9.81 / n)
        model = FitnessModel(base.masses, base.inertias, limits, base.module_size)
        exact = run_exhaustive(
            model, ExhaustiveSettings(hover_constraint=hover), np.random.default_rng(0)
        )
        ours = run_iterated_local_search(
            model, LocalSearchSettings(hover_constraint=hover), np.random.default_rng(seed)
        )
        assert ours.fitness == pytest.approx(exact.fitness, rel=1e-9)
        if hover:
            assert hover_margins_cells(ours.cells, model)[0] >= 0


def test_hover_constraint_changes_the_answer():
    """A weak module: the unconstrained optimum overloads it; the constrained run must find the
    brute-force best of the layouts that can hover.
    """
    n = 5
    layouts = all_layouts(n)
    base = small_model(n, 11)
    fit = evaluate_cells(layouts, base).fitness
    thrusts = hover_thrusts_cells(layouts, base)
    free_best = int(np.argmax(fit))
    # Module k's max thrust just below its hover thrust in the unconstrained optimum.
    k = int(np.argmax(thrusts[free_best]))
    limits = base.max_thrusts.copy()
    limits[k] = thrusts[free_best, k] - 0.5
    weak = FitnessModel(base.masses, base.inertias, limits, base.module_size)
    feasible = hover_margins_cells(layouts, weak) >= 0
    assert feasible.any() and not feasible[free_best]
    constrained_best = fit[feasible].max()
    assert constrained_best < fit[free_best]

    unconstrained = run_iterated_local_search(weak, OFF, np.random.default_rng(0))
    assert unconstrained.fitness == pytest.approx(fit[free_best], rel=1e-12)
    assert hover_margins_cells(unconstrained.cells, weak)[0] < 0
    constrained = run_iterated_local_search(weak, LocalSearchSettings(), np.random.default_rng(0))
    assert hover_margins_cells(constrained.cells, weak)[0] >= 0
    assert constrained.fitness == pytest.approx(constrained_best, rel=1e-12)


def test_hover_constraint_respected_on_case_inventory_with_weak_modules():
    modules = load_inventory("case1")
    model = FitnessModel.from_modules(modules)
    # Weaken the four heaviest modules below what they carry in the unconstrained result.
    free = run_iterated_local_search(
        model,
        LocalSearchSettings(hover_constraint=False, max_stall_descents=2),
        np.random.default_rng(0),
    )
    thrusts = hover_thrusts_cells(free.cells, model)[0]
    limits = model.max_thrusts.copy()
    heavy = np.argsort(-model.masses)[:4]
    limits[heavy] = thrusts[heavy] * 0.97
    weak = FitnessModel(model.masses, model.inertias, limits, model.module_size)
    assert hover_margins_cells(free.cells, weak)[0] < 0
    result = run_iterated_local_search(
        weak, LocalSearchSettings(max_stall_descents=2), np.random.default_rng(0)
    )
    assert hover_margins_cells(result.cells, weak)[0] >= 0
    canonical_aim(result.cells)


def test_infeasible_hover_raises_named_error():
    base = small_model(6, 3)
    weak = FitnessModel(base.masses, base.inertias, np.full(6, 5.0), base.module_size)  # 5 N each
    with pytest.raises(InfeasibleHoverError, match="hover") as info:
        run_iterated_local_search(
            weak, LocalSearchSettings(max_stall_descents=2), np.random.default_rng(0)
        )
    assert isinstance(info.value, ModquadError)
    assert info.value.best_margin < 0
    assert info.value.best_cells.shape == (6, 2)
    # Switched off, the same modules give a layout.
    assert np.isfinite(run_iterated_local_search(weak, OFF, np.random.default_rng(0)).fitness)


def test_target_fitness_stops_early():
    model = FitnessModel.from_modules(load_inventory("case1"))
    full = run_iterated_local_search(model, OFF, np.random.default_rng(0))
    start = full.best_fitness_history[0]
    target = 0.5 * (start + full.fitness)  # halfway between start and final: reached mid-run
    result = run_iterated_local_search(
        model,
        LocalSearchSettings(hover_constraint=False, target_fitness=target),
        np.random.default_rng(0),
    )
    assert result.stopped_by == "target"
    assert result.fitness >= target
    assert result.generations < full.generations
    assert (
        result.best_fitness_history[-2] < target
    )  # it stopped at the first round that reached it


def test_budget_cancel_and_progress():
    model = FitnessModel.from_modules(load_inventory("case1"))
    reports = []
    result = run_iterated_local_search(
        model,
        OFF,
        np.random.default_rng(0),
        Budget(should_stop=lambda: len(reports) >= 3),
        reports.append,
    )
    assert result.stopped_by == "cancelled"
    assert [p.generation for p in reports] == [1, 2, 3]
    assert all(p.evaluations > 0 for p in reports)
    capped = run_iterated_local_search(
        model, LocalSearchSettings(hover_constraint=False, max_rounds=2), np.random.default_rng(0)
    )
    assert capped.stopped_by == "max_generations" and capped.generations == 2


def test_move_neighbourhood_and_hover_margins_match_reference():
    """Incremental sums/connectivity/margins against full recomputation on a case inventory."""
    model = FitnessModel.from_modules(load_inventory("case2"))
    rng = np.random.default_rng(5)
    layout = LayoutState(compact_layout(model.masses, (0.5, 0.0)), model)
    for _ in range(3):
        module, target, sums, collinear = layout.moves()
        cells = np.repeat(layout.cells[None], module.size, axis=0)
        cells[np.arange(module.size), module] = target
        for c in cells[::7]:
            canonical_aim(c)  # moves keep the layout connected and overlap-free
        np.testing.assert_allclose(
            fitness_from_raw_sums(sums, model, collinear).fitness,
            evaluate_cells(cells, model).fitness,
            rtol=1e-9,
        )
        x, y = layout.coords_after_moves(module, target)
        np.testing.assert_allclose(
            margins_from_sums(sums, x, y, model),
            hover_margins_cells(cells, model),
            rtol=1e-9,
            atol=1e-9,
        )
        layout.set(cells[rng.integers(module.size)])


def test_movable_modules_match_removal_check():
    """Modules the move neighbourhood may lift are exactly those whose removal keeps the layout
    connected (shapes with holes and necks included: all 8-cell polyominoes, random masses).
    """
    rng = np.random.default_rng(2)
    shapes = fixed_polyominoes(8)
    model = small_model(8, 1)
    for k in rng.choice(len(shapes), size=60, replace=False):
        cells = shapes[k][rng.permutation(8)]
        movable = set(LayoutState(cells, model).movable().tolist())
        for i in range(8):
            try:
                canonical_aim(np.delete(cells, i, axis=0))
                connected = True
            except ModquadError:
                connected = False
            assert (i in movable) == connected
    ring = np.array([[0, 0], [1, 0], [2, 0], [2, 1], [2, 2], [1, 2], [0, 2], [0, 1]])  # a hole
    assert LayoutState(ring, small_model(8, 2)).movable().tolist() == list(range(8))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"max_stall_descents": -1},
        {"kick_size": 0},
        {"max_rounds": 0},
        {"max_rounds": 1.5},
        {"kick_size": True},
        {"hover_constraint": "yes"},
        {"target_fitness": float("nan")},
        {"target_fitness": "high"},
    ],
)
def test_settings_validation(kwargs):
    with pytest.raises(SettingsError):
        LocalSearchSettings(**kwargs)


def test_wrong_settings_type_rejected():
    model = small_model(4, 0)
    with pytest.raises(SettingsError, match="LocalSearchSettings"):
        run_iterated_local_search(model, object(), np.random.default_rng(0))
