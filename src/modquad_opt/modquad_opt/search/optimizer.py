"""The contract every optimizer (GA, exhaustive, default local search) follows.

An optimizer is a pure function (:class:`Optimizer`)
``run_X(model, settings, rng, budget, progress) -> OptimizerResult`` over a
:class:`~modquad_opt.model.fitness.FitnessModel`; it never imports rclpy. Layouts are integer grid
cells (n, 2); the planner turns the best one into a :class:`FlightStructure`. Every optimizer
starts its :class:`Budget` when it is called (``budget.start()``) and takes its stop checks and
its progress times from the one :class:`BudgetTimer` that returns.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
import time
from typing import Protocol, TypeVar

import numpy as np
import numpy.typing as npt

from modquad_opt.model.fitness import FitnessModel


class StopReason(StrEnum):
    """Why an optimizer stopped; the values are the strings the service reports in
    ``stopped_by`` (a StrEnum compares equal to, and formats as, its value).
    """

    #: The best fitness repeated K generations (GA) / K descents without improvement (default).
    CONVERGED = "converged"
    #: The generation / improvement-round cap was reached.
    MAX_GENERATIONS = "max_generations"
    #: The budget's time limit ran out; the result is the best so far.
    TIME_LIMIT = "time_limit"
    #: ``should_stop`` returned True; the result is the best so far.
    CANCELLED = "cancelled"
    #: A requested target fitness was reached (default optimizer).
    TARGET = "target"
    #: Every layout was evaluated (exhaustive): the result is the global optimum.
    COMPLETE = "complete"


@dataclass(frozen=True)
class Progress:
    """Reported after every generation / improvement step."""

    generation: int
    best_fitness: float
    evaluations: int
    elapsed: float  # s since the optimizer started (BudgetTimer.elapsed)
    #: Certified upper bound of the optimum (exact methods only; None for the heuristics).
    upper_bound: float | None = None


ProgressCallback = Callable[[Progress], None]
#: A monotonic clock in s (``time.perf_counter`` unless a test injects another).
Clock = Callable[[], float]


@dataclass(frozen=True)
class Budget:
    """When an optimizer must stop early. Immutable and holds no start time: an optimizer starts
    it when called (:meth:`start`), so one Budget can be built early and reused.

    Attributes
    ----------
    time_limit : float
        Wall-clock limit in s from the start of the optimizer; 0 means none. An optimizer checks
        it between generations and returns its best so far (``StopReason.TIME_LIMIT``).
    should_stop : callable or None
        Polled between generations; True cancels (``StopReason.CANCELLED``).
    clock : callable or None
        The clock (s) to time with; None = ``time.perf_counter``, looked up at :meth:`start`.
    """

    time_limit: float = 0.0
    should_stop: Callable[[], bool] | None = None
    clock: Clock | None = None

    def start(self) -> BudgetTimer:
        """The running budget of one optimizer call, timed from now."""
        clock = self.clock if self.clock is not None else time.perf_counter
        return BudgetTimer(self, clock, clock())


@dataclass(frozen=True)
class BudgetTimer:
    """A :class:`Budget` started at ``started`` (s, on ``clock``): what an optimizer polls."""

    budget: Budget
    clock: Clock
    started: float

    def elapsed(self) -> float:
        """S since the optimizer started."""
        return self.clock() - self.started

    def exhausted(self) -> StopReason | None:
        """The reason to stop now, or None."""
        if self.budget.should_stop is not None and self.budget.should_stop():
            return StopReason.CANCELLED
        if self.budget.time_limit > 0 and self.elapsed() >= self.budget.time_limit:
            return StopReason.TIME_LIMIT
        return None


#: No time limit and no cancellation: the default of every optimizer (immutable, so sharing it
#: is safe; it is started at each call, never at import).
UNLIMITED = Budget()


@dataclass(frozen=True, eq=False)
class OptimizerResult:
    """Outcome of one optimizer run.

    Attributes
    ----------
    cells : int array (n, 2)
        Best layout found.
    fitness : float
        Its fitness (-inf if no over-actuated layout was found).
    evaluations : int
        Fitness evaluations made (for the exhaustive baseline: layouts evaluated).
    generations : int
        Generations (GA) or improvement rounds run.
    best_fitness_history : tuple[float, ...]
        Best fitness after each generation; entry 0 is the initial population.
    best_cells_history : tuple[int array (n, 2), ...]
        Best layout after each generation (same indexing), for the paper's Fig. 5 / Table I.
    stopped_by : StopReason
        Why it stopped (see :class:`StopReason`).
    upper_bound : float or None
        No layout is fitter than this (exact method; None for the others).
    """

    cells: npt.NDArray[np.int64]
    fitness: float
    evaluations: int
    generations: int
    best_fitness_history: tuple[float, ...]
    best_cells_history: tuple[npt.NDArray[np.int64], ...]
    stopped_by: StopReason
    #: Certified upper bound of the global optimum: the exact method only (== fitness when it
    #: stopped complete; above it after a time limit); None for the heuristics.
    upper_bound: float | None = None


SettingsT = TypeVar("SettingsT", contravariant=True)


class Optimizer(Protocol[SettingsT]):
    """The signature every optimizer has: :func:`modquad_opt.search.ga.run_ga` (``GASettings``),
    :func:`modquad_opt.search.exhaustive.run_exhaustive` (``ExhaustiveSettings``; ``rng`` unused)
    and
    :func:`modquad_opt.search.iterated_local_search.run_iterated_local_search`
    (``LocalSearchSettings``, the ``default`` method).

    ``budget`` is started at the call; ``progress`` is called after every generation / round /
    shape. Bad settings raise a :class:`~modquad_opt.errors.SettingsError`.
    """

    def __call__(
        self,
        model: FitnessModel,
        settings: SettingsT,
        rng: np.random.Generator,
        budget: Budget = UNLIMITED,
        progress: ProgressCallback | None = None,
    ) -> OptimizerResult: ...
