"""The contract every optimizer shares: signature, StopReason, and one budget timed from the call.

The budget tests use an injected or patched clock, never the wall clock: a frozen clock makes
every elapsed time exactly 0 when the budget is started at the call.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import time

import numpy as np
import pytest

from modquad_common.module_model import random_inventory
from modquad_opt import search
from modquad_opt.errors import UnknownMethodError
from modquad_opt.model.fitness import FitnessModel
from modquad_opt.planner import PlannerSettings
from modquad_opt.search import registry
from modquad_opt.search.branch_and_bound import ExactSettings, run_exact
from modquad_opt.search.exhaustive import ExhaustiveSettings, run_exhaustive
from modquad_opt.search.ga import GASettings, run_ga
from modquad_opt.search.iterated_local_search import LocalSearchSettings, run_iterated_local_search
from modquad_opt.search.optimizer import Budget, StopReason, UNLIMITED

GA_SMALL = GASettings(
    pop_size=40,
    generations=30,
    tournament_size=8,
    children=4,
    crossover_probability=0.9,
    patience=1000,
)
SEARCH = LocalSearchSettings(hover_constraint=False, max_stall_descents=3)
EXHAUSTIVE = ExhaustiveSettings()
OPTIMIZERS = {
    "ga": (run_ga, GA_SMALL),
    "exhaustive": (run_exhaustive, EXHAUSTIVE),
    "default": (run_iterated_local_search, SEARCH),
    "exact": (run_exact, ExactSettings()),
}


class FakeClock:
    """A clock (s) that moves only when told: ``step`` s per reading, or by ``advance``."""

    def __init__(self, now: float, step: float = 0.0) -> None:
        self.now = now
        self.step = step

    def __call__(self) -> float:
        value = self.now
        self.now += self.step
        return value

    def advance(self, seconds: float) -> None:
        self.now += seconds


@pytest.fixture(scope="module")
def model():
    modules = random_inventory(5, np.random.default_rng(4), 0.4)
    return FitnessModel.from_modules(modules, module_size=0.4)


def test_every_optimizer_has_the_protocol_signature():
    for run, _ in OPTIMIZERS.values():
        parameters = inspect.signature(run).parameters
        assert list(parameters) == ["model", "settings", "rng", "budget", "progress"]
        assert parameters["budget"].default is UNLIMITED
        assert parameters["progress"].default is None


def test_stop_reasons_are_the_service_strings():
    assert [reason.value for reason in StopReason] == [
        "converged",
        "max_generations",
        "time_limit",
        "cancelled",
        "target",
        "complete",
    ]
    assert StopReason.TIME_LIMIT == "time_limit" and f"{StopReason.COMPLETE}" == "complete"
    assert str(StopReason.CANCELLED) == "cancelled"


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_default_budget_is_timed_from_the_call_not_from_import(name, model, monkeypatch):
    """B008: a ``Budget()`` default argument took its start time at import, so a direct
    caller's elapsed times counted from import. Frozen long after import, the clock must give
    elapsed == 0 for every progress report of a call.
    """
    run, settings = OPTIMIZERS[name]
    clock = FakeClock(time.perf_counter() + 1000.0)  # a call 1000 s after import
    monkeypatch.setattr(time, "perf_counter", clock)
    reports = []
    result = run(model, settings, np.random.default_rng(0), progress=reports.append)
    assert reports, "every optimizer reports progress"
    assert [report.elapsed for report in reports] == [0.0] * len(reports)
    assert result.stopped_by != StopReason.TIME_LIMIT


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_a_budget_built_early_starts_at_the_call(name, model):
    run, settings = OPTIMIZERS[name]
    clock = FakeClock(50.0)
    budget = Budget(time_limit=5.0, clock=clock)
    clock.advance(100.0)  # the budget waits longer than its limit before the optimizer runs
    reports = []
    result = run(model, settings, np.random.default_rng(0), budget, reports.append)
    assert result.stopped_by != StopReason.TIME_LIMIT
    assert [report.elapsed for report in reports] == [0.0] * len(reports)
    # The same budget serves a second call, timed from that call.
    again = run(model, settings, np.random.default_rng(0), budget)
    assert again.stopped_by == result.stopped_by and again.generations == result.generations


def test_time_limit_counts_on_the_injected_clock(model):
    clock = FakeClock(0.0, step=1.0)  # every reading is one second later
    reports = []
    result = run_ga(
        model, GA_SMALL, np.random.default_rng(0), Budget(3.0, clock=clock), reports.append
    )
    assert result.stopped_by == StopReason.TIME_LIMIT
    assert 0 < result.generations < GA_SMALL.generations
    elapsed = [report.elapsed for report in reports]
    assert elapsed == sorted(elapsed) and elapsed[-1] < 3.0 + len(reports)


def test_budget_started_twice_gives_independent_timers():
    clock = FakeClock(10.0)
    budget = Budget(time_limit=2.0, clock=clock)
    first = budget.start()
    clock.advance(2.5)
    second = budget.start()
    assert first.exhausted() == StopReason.TIME_LIMIT and first.elapsed() == 2.5
    assert second.exhausted() is None and second.elapsed() == 0.0
    cancelled = Budget(should_stop=lambda: True, clock=clock).start()
    assert cancelled.exhausted() == StopReason.CANCELLED


# ---------------------------------------------------------------- the registry of methods

SIGNATURE = ["model", "settings", "rng", "budget", "progress"]


def declared_optimizers() -> set:
    """Every public function of a modquad_opt.search module with the Optimizer signature."""
    found = set()
    for info in pkgutil.iter_modules(search.__path__, search.__name__ + "."):
        module = importlib.import_module(info.name)
        for name, value in inspect.getmembers(module, inspect.isfunction):
            if value.__module__ == module.__name__ and not name.startswith("_"):
                if list(inspect.signature(value).parameters) == SIGNATURE:
                    found.add(value)
    return found


def test_every_optimizer_is_registered():
    loaded = {registry.OPTIMIZERS[m](PlannerSettings(method=m))[0] for m in registry.METHODS}
    assert loaded == declared_optimizers()
    assert registry.METHODS == tuple(registry.OPTIMIZERS) and "default" in registry.METHODS
    with pytest.raises(UnknownMethodError, match="choose one of default"):
        registry.check_method("annealing")


@pytest.mark.parametrize("method", registry.METHODS)
def test_every_registered_method_runs_as_the_contract_says(method, model):
    optimizer, settings = registry.optimizer_for(PlannerSettings(method=method))
    polls = iter(range(3))
    cancel = Budget(should_stop=lambda: next(polls, None) is None)  # at the 4th poll
    result = optimizer(model, settings, np.random.default_rng(0), cancel)
    assert result.cells.shape == (5, 2) and isinstance(result.stopped_by, StopReason)
    assert len(result.best_fitness_history) == len(result.best_cells_history)
    assert result.fitness == max(result.best_fitness_history)
