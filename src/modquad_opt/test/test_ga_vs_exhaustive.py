"""The optimizers against the exact optimum for small heterogeneous inventories (paper Fig. 7).

Measured with ``benchmarks/bench_ga_optimality.py`` (20 seeds): the paper's GA2, as published,
reaches the exhaustive optimum in 15/20 seeds at n = 5, 15/20 at n = 6 and 1/20 at n = 7 (worst
relative gap 4.2e-2). Alg. 1 converges prematurely: once PopSelect has filled the population with
copies of the best, every tournament returns it and the search only samples one crossover away
from it (e.g. a converged n = 5 tree has 37 distinct crossover children, none better). GA1 (3x the
population) reaches it in 20/20 at n = 5. modquad's default optimizer reaches it in 20/20 for
every n here. These tests pin those facts with margins.
"""

import numpy as np
import pytest

from modquad_common.module_model import random_inventory
from modquad_opt.model.fitness import FitnessModel
from modquad_opt.search.exhaustive import ExhaustiveSettings, run_exhaustive
from modquad_opt.search.ga import PRESETS, run_ga
from modquad_opt.search.iterated_local_search import LocalSearchSettings, run_iterated_local_search

SEEDS = 20


def small_case(n):
    modules = random_inventory(n, np.random.default_rng(100 + n), module_size=0.4)
    model = FitnessModel.from_modules(modules)
    optimum = run_exhaustive(model, ExhaustiveSettings())
    assert optimum.stopped_by == "complete" and np.isfinite(optimum.fitness)
    return model, optimum.fitness


def relative_gap(fitness, optimum):
    return (optimum - fitness) / abs(optimum)


@pytest.mark.parametrize("n", [5, 6, 7])
def test_default_optimizer_finds_the_exhaustive_optimum(n):
    model, optimum = small_case(n)
    hits = 0
    for seed in range(SEEDS):
        result = run_iterated_local_search(
            model, LocalSearchSettings(hover_constraint=False), np.random.default_rng(seed)
        )
        gap = relative_gap(result.fitness, optimum)
        assert gap >= -1e-12  # nothing beats the global optimum
        hits += gap <= 1e-9
    assert hits >= 18, f"default optimizer reached the optimum in {hits} of {SEEDS} seeds"


@pytest.mark.parametrize("n", [5, 6, 7])
def test_ga2_stays_below_and_near_the_optimum(n):
    model, optimum = small_case(n)
    gaps = np.array(
        [
            relative_gap(run_ga(model, PRESETS["ga2"], np.random.default_rng(s)).fitness, optimum)
            for s in range(SEEDS)
        ]
    )
    assert gaps.min() >= -1e-12
    assert gaps.max() <= 0.08, f"GA2 worst gap {gaps.max():.3g} (measured 4.2e-2 at n = 7)"
    if n <= 6:  # measured 15/20; at n = 7 it is 1/20, too rare to pin
        assert np.mean(gaps <= 1e-9) >= 0.5


def test_ga1_finds_the_optimum_at_n5():
    model, optimum = small_case(5)
    hits = sum(
        relative_gap(run_ga(model, PRESETS["ga1"], np.random.default_rng(s)).fitness, optimum)
        <= 1e-9
        for s in range(SEEDS)
    )
    assert hits >= 18, f"GA1 reached the optimum in {hits} of {SEEDS} seeds"
