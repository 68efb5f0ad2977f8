"""The planning front door: modules + settings -> the best flight structure and its statistics.

Dispatches to the optimizers (:class:`~.optimizer.Optimizer`: ``default`` = the iterated local search, the paper's GA presets ``ga1``/``ga2``,
the ``exhaustive`` baseline), then re-evaluates the winner with the plain per-structure forms
(SVD of D_bar, pinv hover allocation) so every reported figure comes from the reference
computation, not the optimizer's vectorised shortcut. Used by the CLI and the planner node.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import numpy.typing as npt
from threadpoolctl import threadpool_limits

from .errors import SettingsError, UnknownMethodError
from .fitness import (
    DEFAULT_LAMBDA1,
    DEFAULT_LAMBDA2,
    DEFAULT_LAMBDA3,
    DEFAULT_MODULE_SIZE,
    FitnessModel,
    structure_fitness,
)
from .inventory import Module, validate_modules
from .optimizer import Budget, Optimizer, OptimizerResult, ProgressCallback, StopReason
from .structure import FlightStructure

METHODS = ("default", "ga1", "ga2", "exhaustive")
#: Seeds are drawn below this bound when none is given, so the used seed fits an int64 message field;
#: the planner node's ``seed`` parameter has the same upper bound.
SEED_BOUND = 2**62


def check_method(method: str) -> None:
    """Raise UnknownMethodError unless ``method`` is one of :data:`METHODS`."""
    if method not in METHODS:
        raise UnknownMethodError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")


@dataclass(frozen=True)
class PlannerSettings:
    """What to plan with.

    Attributes
    ----------
    method : str
        One of :data:`METHODS`.
    seed : int or None
        RNG seed; None draws a fresh one (reported in the result, so the run can be repeated).
    module_size : float
        l, m.
    lambda1, lambda2 : float
        Fitness weights (eq. fitness), >= 0 and not both 0.
    lambda3 : float
        1/N^2, >= 0: weight of the minimum-norm hover thrust energy (beyond the paper; 0 = the
        paper's fitness exactly).
    time_limit : float
        s; 0 = no limit. The optimizer returns its best so far when it runs out.
    hover_constraint : bool
        Default method only: return only layouts whose minimum-norm hover allocation stays within
        every module's max_thrust. The paper presets never apply it (as published); the exhaustive
        baseline applies it when set.
    """

    method: str = "default"
    seed: Optional[int] = None
    module_size: float = DEFAULT_MODULE_SIZE
    lambda1: float = DEFAULT_LAMBDA1
    lambda2: float = DEFAULT_LAMBDA2
    lambda3: float = DEFAULT_LAMBDA3
    time_limit: float = 0.0
    hover_constraint: bool = True

    def validated(self) -> "PlannerSettings":
        """Return self after checking every field (raises UnknownMethodError / SettingsError)."""
        check_method(self.method)
        if self.seed is not None and not (0 <= int(self.seed) < 2**63):
            raise SettingsError(f"seed must be in [0, 2^63), got {self.seed}")
        for name in ("module_size", "lambda1", "lambda2", "lambda3", "time_limit"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise SettingsError(f"{name} must be a finite number, got {value!r}")
        if self.module_size <= 0:
            raise SettingsError(f"module_size must be > 0 m, got {self.module_size}")
        if self.lambda1 < 0 or self.lambda2 < 0 or (self.lambda1 == 0 and self.lambda2 == 0):
            raise SettingsError(f"lambda1, lambda2 must be >= 0 and not both 0, got {self.lambda1}, {self.lambda2}")
        if self.lambda3 < 0:
            raise SettingsError(f"lambda3 must be >= 0 (1/N^2), got {self.lambda3}")
        if self.time_limit < 0:
            raise SettingsError(f"time_limit must be >= 0 s (0 = none), got {self.time_limit}")
        return self


@dataclass(frozen=True, eq=False)
class PlanResult:
    """A planned structure with the figures every consumer reports.

    ``fitness``, ``condition`` and ``sigma_min`` come from an SVD of D_bar of the returned
    structure; ``hover_thrusts`` (N, per module) and ``hover_margin`` (N, min of max_thrust -
    hover thrust) from pinv(W). ``best_fitness_history[k]`` / ``best_cells_history[k]`` are the best
    after generation k (0 = initial population). ``wall_time`` is the optimizer's time in s.
    """

    structure: FlightStructure
    fitness: float
    condition: float
    sigma_min: float
    hover_margin: float
    hover_thrusts: npt.NDArray[np.float64]
    settings: PlannerSettings
    seed: int
    evaluations: int
    generations: int
    wall_time: float
    stopped_by: StopReason
    best_fitness_history: tuple[float, ...]
    best_cells_history: tuple[npt.NDArray[np.int64], ...]


def _run_optimizer(
    model: FitnessModel,
    settings: PlannerSettings,
    rng: np.random.Generator,
    budget: Budget,
    progress: Optional[ProgressCallback],
) -> OptimizerResult:
    # Imported here so a broken optional optimizer cannot stop the others from loading.
    optimizer: Optimizer
    if settings.method in ("ga1", "ga2"):
        from .ga import PRESETS, run_ga

        optimizer, optimizer_settings = run_ga, PRESETS[settings.method]
    elif settings.method == "exhaustive":
        from .exhaustive import ExhaustiveSettings, run_exhaustive

        optimizer = run_exhaustive
        optimizer_settings = ExhaustiveSettings(hover_constraint=settings.hover_constraint)
    else:
        from .iterated_local_search import LocalSearchSettings, run_iterated_local_search

        optimizer = run_iterated_local_search
        optimizer_settings = LocalSearchSettings(hover_constraint=settings.hover_constraint)
    return optimizer(model, optimizer_settings, rng, budget, progress)


def plan(
    modules: Sequence[Module],
    settings: Optional[PlannerSettings] = None,
    progress: Optional[ProgressCallback] = None,
    should_stop=None,
) -> PlanResult:
    """Plan a flight structure for ``modules`` (validated) with ``settings`` (validated; None =
    the defaults).

    ``progress`` is called after every generation; ``should_stop()`` is polled between
    generations to cancel (the best so far is returned). Raises a ModquadError subclass for bad
    input.
    """
    modules = validate_modules(modules)
    settings = (PlannerSettings() if settings is None else settings).validated()
    seed = int(settings.seed) if settings.seed is not None else int(np.random.SeedSequence().entropy % SEED_BOUND)
    rng = np.random.default_rng(seed)
    model = FitnessModel.from_modules(
        modules, settings.module_size, settings.lambda1, settings.lambda2, settings.lambda3
    )
    start = time.perf_counter()
    # The optimizers' matrix products are skinny ((5P, n) @ (n, 2)); a threaded BLAS makes them
    # up to 15x slower on a 2-core machine (measured: 11 ms vs 0.6 ms at n = 37), so plan on one.
    with threadpool_limits(limits=1, user_api="blas"):
        result = _run_optimizer(model, settings, rng, Budget(settings.time_limit, should_stop), progress)
    wall_time = time.perf_counter() - start
    structure = FlightStructure(modules, result.cells, settings.module_size)
    reference = structure_fitness(structure, settings.lambda1, settings.lambda2, settings.lambda3)
    return PlanResult(
        structure=structure,
        fitness=reference.fitness,
        condition=reference.condition,
        sigma_min=reference.sigma_min,
        hover_margin=reference.hover_margin,
        hover_thrusts=reference.hover_thrusts,
        settings=settings,
        seed=seed,
        evaluations=int(result.evaluations),
        generations=int(result.generations),
        wall_time=wall_time,
        stopped_by=result.stopped_by,
        best_fitness_history=tuple(float(f) for f in result.best_fitness_history),
        best_cells_history=tuple(result.best_cells_history),
    )
