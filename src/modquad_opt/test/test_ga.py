"""Tests of the paper's GA (Alg. 1): presets, settings validation, determinism, elitism, the K
stopping rule, evaluation accounting, the budget, and the five-module optimum (Fig. 3f).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from modquad_common.inventory import load_inventory
from modquad_common.module_model import random_inventory
from modquad_opt.errors import SettingsError
from modquad_opt.model.fitness import evaluate_cells, FitnessModel
from modquad_opt.search.ga import GA1, GA2, GASettings, PRESETS, run_ga, tournament
from modquad_opt.search.optimizer import Budget
from modquad_opt.search.tree_ops import chain_population, crossover_batch

SMALL = GASettings(
    pop_size=60,
    generations=40,
    tournament_size=10,
    children=6,
    crossover_probability=0.9,
    patience=5,
)


@pytest.fixture(scope="module")
def model():
    rng = np.random.default_rng(11)
    return FitnessModel.from_modules(random_inventory(9, rng, 0.4), module_size=0.4)


def test_presets_are_table_ii():
    assert PRESETS == {"ga1": GA1, "ga2": GA2}
    assert dataclasses.astuple(GA1) == (3000, 100, 100, 30, 0.95, 10)
    assert dataclasses.astuple(GA2) == (1000, 100, 100, 30, 0.95, 10)
    with pytest.raises(dataclasses.FrozenInstanceError):
        GA1.pop_size = 5


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("pop_size", 0, "pop_size must be an integer >= 1"),
        ("generations", -3, "generations must be an integer >= 1"),
        ("tournament_size", 2.5, "tournament_size must be an integer"),
        ("children", True, "children must be an integer"),
        ("patience", 0, "patience must be an integer >= 1"),
        ("crossover_probability", 1.5, r"crossover_probability must be a number in \[0, 1\]"),
        ("crossover_probability", math.nan, "crossover_probability"),
        ("crossover_probability", "0.5", "crossover_probability"),
    ],
)
def test_settings_validation(field, value, message):
    with pytest.raises(SettingsError, match=message):
        dataclasses.replace(SMALL, **{field: value})


def test_run_ga_rejects_other_settings(model):
    with pytest.raises(SettingsError, match="GASettings"):
        run_ga(model, {"pop_size": 10}, np.random.default_rng(0))


def test_tournament_takes_the_best_entrant_with_random_ties():
    fitness = np.array([-5.0, -1.0, -np.inf, -1.0, -3.0])
    rng = np.random.default_rng(2)
    winners = tournament(fitness, 4000, 5, rng)
    # Draws are with replacement: P(no entrant is 1 or 3) = (3/5)^5 = 0.078 for 5 entrants.
    top = np.isin(winners, [1, 3])
    assert abs(top.mean() - (1 - 0.6**5)) < 0.02
    # Ties between the two -1.0 members split evenly.
    assert abs(np.mean(winners[top] == 1) - 0.5) < 0.03
    # A tournament of one is a uniform draw.
    assert np.all(np.isin(tournament(fitness, 50, 1, rng), np.arange(5)))
    all_inf = tournament(np.full(4, -np.inf), 2000, 3, rng)
    assert np.bincount(all_inf, minlength=4).min() > 400


def test_ga_is_deterministic_for_a_seed(model):
    a = run_ga(model, SMALL, np.random.default_rng(7))
    b = run_ga(model, SMALL, np.random.default_rng(7))
    assert a.best_fitness_history == b.best_fitness_history
    assert a.evaluations == b.evaluations and a.stopped_by == b.stopped_by
    for x, y in zip(a.best_cells_history, b.best_cells_history, strict=True):
        np.testing.assert_array_equal(x, y)


def test_history_is_elitist_and_stops_by_the_k_rule(model):
    k = SMALL.patience
    for seed in range(4):
        result = run_ga(model, SMALL, np.random.default_rng(seed))
        history = np.array(result.best_fitness_history)
        assert len(history) == result.generations + 1 == len(result.best_cells_history)
        assert history[0] == -np.inf  # serial chains
        assert np.all(np.diff(history[1:]) >= 0) and history[1] >= history[0]
        # Every recorded layout has the recorded fitness, and the result is the last one.
        np.testing.assert_array_equal(
            evaluate_cells(np.stack(result.best_cells_history), model).fitness, history
        )
        np.testing.assert_array_equal(result.cells, result.best_cells_history[-1])
        assert result.fitness == history[-1]
        # stall[g]: generations since the best last changed, as of generation g.
        stall = np.zeros(len(history), dtype=int)
        for g in range(1, len(history)):
            stall[g] = stall[g - 1] + 1 if history[g] == history[g - 1] else 0
        if result.stopped_by == "converged":
            assert stall[-1] == k and np.all(stall[:-1] < k)
        else:
            assert result.stopped_by == "max_generations"
            assert result.generations == SMALL.generations and np.all(stall < k)


def test_evaluations_count_only_crossover_children(model):
    # No crossover: copies inherit cached fitness, nothing is evaluated after the chains, the
    # best stays -inf and the K rule stops the run after exactly K generations.
    settings = dataclasses.replace(SMALL, crossover_probability=0.0)
    result = run_ga(model, settings, np.random.default_rng(1))
    assert result.evaluations == settings.pop_size
    assert result.generations == settings.patience and result.stopped_by == "converged"
    assert result.fitness == -np.inf
    # Always crossover: every child is evaluated.
    settings = dataclasses.replace(SMALL, crossover_probability=1.0, patience=1000, generations=7)
    result = run_ga(model, settings, np.random.default_rng(1))
    assert result.stopped_by == "max_generations" and result.generations == 7
    assert (
        result.evaluations == settings.pop_size + 7 * settings.tournament_size * settings.children
    )


def test_progress_is_reported_every_generation(model):
    reports = []
    result = run_ga(model, SMALL, np.random.default_rng(3), progress=reports.append)
    assert [p.generation for p in reports] == list(range(1, result.generations + 1))
    assert [p.best_fitness for p in reports] == list(result.best_fitness_history[1:])
    assert reports[-1].evaluations == result.evaluations
    assert all(a.elapsed <= b.elapsed for a, b in zip(reports, reports[1:], strict=False))


def test_budget_cancel_and_time_limit(model):
    reports = []
    budget = Budget(should_stop=lambda: len(reports) >= 3)
    result = run_ga(
        model,
        dataclasses.replace(SMALL, patience=1000),
        np.random.default_rng(0),
        budget,
        reports.append,
    )
    assert result.stopped_by == "cancelled" and result.generations == 3
    assert len(result.best_fitness_history) == 4
    result = run_ga(model, GA2, np.random.default_rng(0), Budget(time_limit=1e-9))
    assert result.stopped_by == "time_limit" and result.generations == 0
    assert result.evaluations == GA2.pop_size and result.fitness == -np.inf


def test_ga2_finds_the_plus_shape_of_five_equal_modules():
    model = FitnessModel.from_modules(load_inventory("five_equal"))
    result = run_ga(model, GA2, np.random.default_rng(0))
    cells = result.cells
    # The plus (Fig. 3f): one module with the four others on its four faces.
    centre = cells[np.argmin(np.abs(cells - cells.mean(axis=0)).sum(axis=1))]
    arms = {tuple(c) for c in (cells - centre)}
    assert arms == {(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)}
    assert result.stopped_by == "converged"
    # Nothing fitter exists among a broad random sample of five-module trees.
    rng = np.random.default_rng(5)
    pool_cells, pool_parent = chain_population(5, 2000, rng)
    best_other = -np.inf
    for _ in range(6):
        pool_cells, pool_parent = crossover_batch(pool_cells, pool_parent, rng)
        best_other = max(best_other, evaluate_cells(pool_cells, model).fitness.max())
    assert result.fitness >= best_other
