"""The planning front door: modules + settings -> the best flight structure and its statistics.

Dispatches to the optimizer of the method (:mod:`.search.registry`: ``default`` = the iterated
local search, the paper's GA presets ``ga1``/``ga2``, the ``exhaustive`` baseline), then
re-evaluates the winner with the plain per-structure forms (SVD of D_bar, pinv hover allocation)
so every reported figure comes from the reference computation, not the optimizer's vectorised
shortcut. Used by the CLI and the planner node.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import math
import time
from typing import cast

import numpy as np
import numpy.typing as npt
from threadpoolctl import threadpool_limits

from modquad_common.inventory import Module, validate_modules
from modquad_common.limits import check_lambda, check_module_size, check_time_limit, quote
from modquad_common.module_model import DEFAULT_MODULE_SIZE
from modquad_common.structure import FlightStructure
from modquad_opt.model.fitness import (
    DEFAULT_LAMBDA1,
    DEFAULT_LAMBDA2,
    DEFAULT_LAMBDA3,
    FitnessModel,
    structure_fitness,
    StructureFitness,
)
from modquad_opt.search.optimizer import Budget, OptimizerResult, ProgressCallback, StopReason
from modquad_opt.search.registry import check_method, optimizer_for

from .errors import NoOverActuatedLayoutError, SettingsError

#: Seeds are drawn below this bound when none is given, so the used seed fits an int64 message
#: field; the planner node's ``seed`` parameter has the same upper bound.
SEED_BOUND = 2**62


#: What to do when an optimizer stopped (by this reason) without an over-actuated layout.
_NO_LAYOUT_ADVICE = {
    StopReason.TIME_LIMIT: "give it a longer time_limit",
    StopReason.CANCELLED: "it was cancelled before finding one",
}


@dataclass(frozen=True)
class PlannerSettings:
    """What to plan with.

    Attributes
    ----------
    method : str
        One of :data:`~.search.registry.METHODS`.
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
    seed: int | None = None
    module_size: float = DEFAULT_MODULE_SIZE
    lambda1: float = DEFAULT_LAMBDA1
    lambda2: float = DEFAULT_LAMBDA2
    lambda3: float = DEFAULT_LAMBDA3
    time_limit: float = 0.0
    hover_constraint: bool = True

    def validated(self) -> PlannerSettings:
        """Return self after checking every field (raises UnknownMethodError / SettingsError)."""
        check_method(self.method)
        if self.seed is not None and (
            isinstance(self.seed, bool)
            or not isinstance(self.seed, (int, np.integer))
            or not 0 <= int(self.seed) < 2**63
        ):
            raise SettingsError(f"seed must be an integer in [0, 2^63), got {quote(self.seed)}")
        check_module_size(self.module_size, "module_size", SettingsError)
        check_lambda(self.lambda1, "lambda1", SettingsError)
        check_lambda(self.lambda2, "lambda2", SettingsError)
        check_lambda(self.lambda3, "lambda3", SettingsError)
        if self.lambda1 == 0 and self.lambda2 == 0:
            raise SettingsError("lambda1 and lambda2 must not both be 0")
        check_time_limit(self.time_limit, "time_limit", SettingsError)
        if not isinstance(self.hover_constraint, (bool, np.bool_)):
            raise SettingsError(
                f"hover_constraint must be a bool, got {quote(self.hover_constraint)}"
            )
        return self


@dataclass(frozen=True, eq=False)
class PlanResult:
    """A planned structure with the figures every consumer reports.

    ``fitness``, ``condition`` and ``sigma_min`` come from an SVD of D_bar of the returned
    structure; ``hover_thrusts`` (N, per module) and ``hover_margin`` (N, min of max_thrust -
    hover thrust) from pinv(W). ``best_fitness_history[k]`` / ``best_cells_history[k]`` are the
    best after generation k (0 = initial population). ``wall_time`` is the optimizer's time in s.
    ``upper_bound`` is the certified bound of the optimum (method ``exact``; NaN for the others):
    no layout is fitter, and :attr:`gap` says how far ``fitness`` can be from the optimum.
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
    upper_bound: float = math.nan

    @property
    def gap(self) -> float:
        """Certified relative gap (upper_bound - fitness) / |fitness| >= 0: 0 = the proven optimum;
        NaN without a bound (heuristic methods).
        """
        return certified_gap(self.fitness, self.upper_bound, self.stopped_by)


def certified_gap(fitness: float, upper_bound: float, stopped_by: StopReason | str) -> float:
    """(upper_bound - fitness) / |fitness|, >= 0; exactly 0 for a search that completed; NaN when
    there is no bound or no finite fitness.
    """
    if not (math.isfinite(upper_bound) and math.isfinite(fitness)):
        return math.nan
    if stopped_by == StopReason.COMPLETE:
        return 0.0
    return max(0.0, (upper_bound - fitness) / max(abs(fitness), 1e-300))


def _run_optimizer(
    model: FitnessModel,
    settings: PlannerSettings,
    rng: np.random.Generator,
    budget: Budget,
    progress: ProgressCallback | None,
) -> OptimizerResult:
    optimizer, optimizer_settings = optimizer_for(settings)
    return optimizer(model, optimizer_settings, rng, budget, progress)


def plan(
    modules: Sequence[Module],
    settings: PlannerSettings | None = None,
    progress: ProgressCallback | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> PlanResult:
    """Plan a flight structure for ``modules`` (validated) with ``settings`` (validated; None =
    the defaults).

    ``progress`` is called after every generation; ``should_stop()`` is polled between
    generations to cancel (the best so far is returned). Raises a ModquadError subclass for bad
    input.
    """
    modules = validate_modules(modules)
    settings = (PlannerSettings() if settings is None else settings).validated()
    # a SeedSequence made without arguments draws its entropy as one int
    fresh = cast(int, np.random.SeedSequence().entropy)
    seed = int(settings.seed) if settings.seed is not None else fresh % SEED_BOUND
    rng = np.random.default_rng(seed)
    model = FitnessModel.from_modules(
        modules, settings.module_size, settings.lambda1, settings.lambda2, settings.lambda3
    )
    start = time.perf_counter()
    # The optimizers' matrix products are skinny ((5P, n) @ (n, 2)); a threaded BLAS makes them
    # up to 15x slower on a 2-core machine (measured: 11 ms vs 0.6 ms at n = 37), so plan on one.
    with threadpool_limits(limits=1, user_api="blas"):
        result = _run_optimizer(
            model, settings, rng, Budget(settings.time_limit, should_stop), progress
        )
    wall_time = time.perf_counter() - start
    structure = FlightStructure(modules, result.cells, settings.module_size)
    reference = structure_fitness(structure, settings.lambda1, settings.lambda2, settings.lambda3)
    if not (structure.over_actuated and math.isfinite(reference.fitness)):
        # Never hand on a collinear (-inf) layout as a plan: e.g. a GA stopped before its first
        # generation still holds its initial population of serial chains.
        raise NoOverActuatedLayoutError(
            f"{settings.method} found no over-actuated layout (stopped by {result.stopped_by} "
            f"after {result.generations} generations, {result.evaluations} evaluations, "
            f"{wall_time:.3g} s): "
            + _NO_LAYOUT_ADVICE.get(result.stopped_by, "try another seed or method"),
            StopReason(result.stopped_by),
        )
    return plan_result_for(
        structure,
        settings,
        seed,
        evaluations=int(result.evaluations),
        generations=int(result.generations),
        wall_time=wall_time,
        stopped_by=result.stopped_by,
        best_fitness_history=tuple(float(f) for f in result.best_fitness_history),
        best_cells_history=tuple(result.best_cells_history),
        reference=reference,
        upper_bound=math.nan if result.upper_bound is None else float(result.upper_bound),
    )


def plan_result_for(
    structure: FlightStructure,
    settings: PlannerSettings,
    seed: int,
    *,
    evaluations: int,
    generations: int,
    wall_time: float,
    stopped_by: StopReason | str,
    best_fitness_history: tuple[float, ...],
    best_cells_history: tuple[npt.NDArray[np.int64], ...],
    reference: StructureFitness | None = None,
    upper_bound: float = math.nan,
) -> PlanResult:
    """A PlanResult for ``structure`` with every figure from the reference forms (SVD of D_bar
    with ``settings``' lambdas, pinv(W) hover; ``reference`` if already computed); the run's own
    figures are passed through.
    """
    if reference is None:
        reference = structure_fitness(
            structure, settings.lambda1, settings.lambda2, settings.lambda3
        )
    return PlanResult(
        structure=structure,
        fitness=reference.fitness,
        condition=reference.condition,
        sigma_min=reference.sigma_min,
        hover_margin=reference.hover_margin,
        hover_thrusts=reference.hover_thrusts,
        settings=settings,
        seed=seed,
        evaluations=int(evaluations),
        generations=int(generations),
        wall_time=wall_time,
        stopped_by=StopReason(stopped_by),
        best_fitness_history=best_fitness_history,
        best_cells_history=best_cells_history,
        upper_bound=max(upper_bound, reference.fitness)
        if math.isfinite(upper_bound)
        else upper_bound,
    )
