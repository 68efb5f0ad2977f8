"""The exact method (branch-and-bound): true bounds, the exhaustive optimum, a certified gap.

* Every node bound is an upper bound of the best completion, checked by enumerating the
  completions of random nodes of random inventories: heterogeneous and equal masses, passive
  modules, lambda3 > 0, unequal Jx / Jy (the 4-element symmetry group), other weights.
* The optimum equals the exhaustive baseline's (n = 4..7, hover constraint on and off) and, with
  passive modules (which the baseline refuses), a brute force over every labelled layout.
* A time limit returns the incumbent with a bound that is at least the true optimum.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from modquad_common.inventory import load_inventory
from modquad_common.module_model import random_inventory
from modquad_common.structure import is_collinear
from modquad_opt.errors import SettingsError
from modquad_opt.model import polyomino
from modquad_opt.model.fitness import evaluate_cells, FitnessModel, hover_margins_cells
from modquad_opt.planner import plan, PlannerSettings
from modquad_opt.search import branch_and_bound as bb
from modquad_opt.search.exhaustive import ExhaustiveSettings, run_exhaustive, xy_isotropic
from modquad_opt.search.optimizer import Budget, StopReason

L = 0.4


def varied_model(rng: np.random.Generator, n: int) -> FitnessModel:
    """A random inventory with the features the bounds must survive (see module docstring)."""
    modules = list(random_inventory(n, rng, L))
    if rng.random() < 0.4:
        for k in rng.choice(n, size=int(rng.integers(1, max(2, n - 3))), replace=False):
            modules[k] = dataclasses.replace(modules[k], max_thrust=0.0)
    if rng.random() < 0.3:
        modules[1] = dataclasses.replace(
            modules[1], mass=modules[0].mass, inertia=modules[0].inertia
        )
    if rng.random() < 0.3:
        jx, jy, jz = modules[2].inertia
        modules[2] = dataclasses.replace(modules[2], inertia=(3.0 * jx, jy, 0.5 * jz))
    weights = [
        (1.0, 1.0, 0.0),
        (1.0, 0.0, 0.0),
        (0.0, 1.0, 0.0),
        (1.0, 1.0, 0.01),
        (5.0, 0.1, 1e-3),
    ]
    lambda1, lambda2, lambda3 = weights[int(rng.integers(len(weights)))]
    return FitnessModel.from_modules(modules, L, lambda1, lambda2, lambda3)


def best_completion(problem: bb._Problem, node: bb._Batch) -> float:
    leaves = bb._complete(problem, node)
    sums = np.concatenate([leaves.unit[:, 1:], leaves.mass[:, 1:]], axis=1)
    return float(bb.fitness_from_raw_sums(sums, problem.model).fitness.max())


@pytest.mark.parametrize("seed", range(4))
def test_every_node_bound_is_an_upper_bound_of_its_best_completion(seed):
    rng = np.random.default_rng(seed)
    checked = 0
    for _ in range(30):
        n = int(rng.integers(4, 8))
        model = varied_model(rng, n)
        if model.n_actuated < 3:
            continue
        order = 8 if xy_isotropic(model) else 4
        shapes, _ = polyomino.orbit_representatives(n, order)
        shapes = shapes[~np.atleast_1d(is_collinear(shapes))]
        shapes = shapes[rng.choice(len(shapes), size=min(3, len(shapes)), replace=False)]
        problem = bb._Problem(model, bb.ExactSettings(), shapes)
        batch = problem.roots(-np.inf)
        for depth in range(n):
            if depth:
                batch = problem.children(batch)
                batch.bound = problem.bound(batch, -np.inf)  # every stage of the bound
            for k in rng.choice(len(batch), size=min(4, len(batch)), replace=False):
                node = batch.take([k])
                best = best_completion(problem, node)
                if np.isfinite(best):
                    # rounding only: the bound is at most ~1e-15 relative below an equal value
                    assert node.bound[0] >= best - 1e-13 * abs(best), (n, depth, model)
                    checked += 1
            if len(batch) > 400:
                batch = batch.take(rng.choice(len(batch), size=400, replace=False))
    assert checked > 300


@pytest.mark.parametrize("n", [4, 5, 6, 7])
@pytest.mark.parametrize("hover", [False, True])
def test_optimum_equals_the_exhaustive_one(n, hover):
    for seed in range(3):
        modules = random_inventory(n, np.random.default_rng(1000 * n + seed), L)
        if hover:
            # tight thrust: the minimum-norm hover allocation excludes many layouts
            weight = sum(m.mass for m in modules) * 9.81
            modules = tuple(dataclasses.replace(m, max_thrust=1.25 * weight / n) for m in modules)
        model = FitnessModel.from_modules(modules, L)
        reference = run_exhaustive(model, ExhaustiveSettings(hover_constraint=hover))
        result = bb.run_exact(
            model, bb.ExactSettings(hover_constraint=hover), np.random.default_rng(seed)
        )
        assert result.stopped_by == StopReason.COMPLETE
        assert result.fitness == pytest.approx(reference.fitness, rel=1e-12)
        assert result.upper_bound == result.fitness
        if hover and np.isfinite(result.fitness):
            assert hover_margins_cells(result.cells, model)[0] >= 0.0
        assert evaluate_cells(result.cells, model).fitness[0] == pytest.approx(result.fitness)


def brute_force(model: FitnessModel, hover: bool) -> float:
    """Best fitness over every labelled layout: fixed polyominoes x all n! assignments."""
    perms = np.array(list(itertools.permutations(range(model.n))))
    best = -np.inf
    for shape in polyomino.fixed_polyominoes(model.n):
        layouts = shape[perms]
        values = evaluate_cells(layouts, model).fitness
        if hover:
            values = np.where(hover_margins_cells(layouts, model) >= 0.0, values, -np.inf)
        best = max(best, float(values.max()))
    return best


@pytest.mark.parametrize(
    "n, passive, lambda3, hover", [(5, 1, 0.0, False), (6, 2, 0.0, True), (6, 2, 0.02, False)]
)
def test_passive_modules_and_lambda3_against_a_brute_force(n, passive, lambda3, hover):
    modules = list(random_inventory(n, np.random.default_rng(7 + n + passive), L))
    for k in range(passive):
        modules[k] = dataclasses.replace(modules[k], max_thrust=0.0)
    model = FitnessModel.from_modules(modules, L, lambda3=lambda3)
    result = bb.run_exact(
        model, bb.ExactSettings(hover_constraint=hover), np.random.default_rng(0)
    )
    assert result.fitness == pytest.approx(brute_force(model, hover), rel=1e-12)


def test_the_exhaustive_baseline_refuses_passive_modules():
    modules = list(load_inventory("five_equal"))
    modules[0] = dataclasses.replace(modules[0], max_thrust=0.0)
    with pytest.raises(SettingsError, match="passive.*exact"):
        run_exhaustive(FitnessModel.from_modules(modules, L))


class JumpingClock:
    """Reads 0 s for the first ``reads`` readings, then 1000 s."""

    def __init__(self, reads: int) -> None:
        self.left = reads

    def __call__(self) -> float:
        self.left -= 1
        return 0.0 if self.left >= 0 else 1000.0


@pytest.mark.parametrize("reads", [2, 6])
def test_a_time_limit_returns_a_certified_gap(reads):
    model = FitnessModel.from_modules(random_inventory(8, np.random.default_rng(3), L))
    optimum = run_exhaustive(model).fitness
    # No incumbent to start from (the search proper, not the default optimizer's warm start):
    # the time runs out after a few batches of nodes.
    timer = Budget(time_limit=1.0, clock=JumpingClock(reads)).start()
    result = bb._search(model, bb.ExactSettings(), timer, None, None)
    assert result.stopped_by == StopReason.TIME_LIMIT
    assert result.upper_bound >= optimum - 1e-12 * abs(optimum)
    assert result.fitness <= optimum + 1e-12 * abs(optimum)
    if np.isfinite(result.fitness):
        assert result.upper_bound >= result.fitness


def test_cancelling_keeps_the_certified_bound():
    model = FitnessModel.from_modules(random_inventory(8, np.random.default_rng(4), L))
    optimum = run_exhaustive(model).fitness
    polls = iter(range(10_000))
    budget = Budget(should_stop=lambda: next(polls) >= 40)
    result = bb.run_exact(model, bb.ExactSettings(), np.random.default_rng(0), budget)
    assert result.stopped_by == StopReason.CANCELLED
    assert result.upper_bound >= optimum - 1e-12 * abs(optimum) >= result.fitness - 1e-9


def test_plan_reports_the_certificate():
    modules = random_inventory(6, np.random.default_rng(5), L)
    result = plan(modules, PlannerSettings(method="exact", seed=1))
    assert result.stopped_by == StopReason.COMPLETE
    assert result.gap == 0.0
    assert result.upper_bound == pytest.approx(result.fitness, rel=1e-12)
    heuristic = plan(modules, PlannerSettings(method="default", seed=1))
    assert np.isnan(heuristic.upper_bound) and np.isnan(heuristic.gap)


def test_settings_are_checked():
    with pytest.raises(SettingsError, match="max_modules"):
        bb.ExactSettings(max_modules=13)
    with pytest.raises(SettingsError, match="hover_constraint"):
        bb.ExactSettings(hover_constraint="yes")  # type: ignore[arg-type]
    model = FitnessModel.from_modules(random_inventory(6, np.random.default_rng(0), L))
    with pytest.raises(SettingsError, match="at most max_modules = 5"):
        bb.run_exact(model, bb.ExactSettings(max_modules=5), np.random.default_rng(0))
