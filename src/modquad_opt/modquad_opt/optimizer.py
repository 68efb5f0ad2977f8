"""What every optimizer (GA, exhaustive, default local search) takes and returns.

Optimizers are pure functions ``run_X(model, settings, rng, budget, progress) -> OptimizerResult``
over a :class:`~modquad_opt.fitness.FitnessModel`; they never import rclpy. Layouts are integer
grid cells (n, 2); the planner turns the best one into a :class:`FlightStructure`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True)
class Progress:
    """Reported after every generation / improvement step."""

    generation: int
    best_fitness: float
    evaluations: int
    elapsed: float  # s since the optimizer started


ProgressCallback = Callable[[Progress], None]


@dataclass(frozen=True)
class Budget:
    """When an optimizer must stop early.

    Attributes
    ----------
    time_limit : float
        Wall-clock limit in s; 0 means none. An optimizer checks it between generations and
        returns its best so far (``stopped_by = "time_limit"``).
    should_stop : callable or None
        Polled between generations; True cancels (``stopped_by = "cancelled"``).
    """

    time_limit: float = 0.0
    should_stop: Optional[Callable[[], bool]] = None
    start: float = field(default_factory=time.perf_counter)

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def exhausted(self) -> Optional[str]:
        """The reason to stop now, or None."""
        if self.should_stop is not None and self.should_stop():
            return "cancelled"
        if self.time_limit > 0 and self.elapsed() >= self.time_limit:
            return "time_limit"
        return None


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
    stopped_by : str
        "converged" (best repeated K generations), "max_generations", "time_limit", "cancelled",
        "target" (reached a requested fitness) or "complete" (exhaustive).
    """

    cells: npt.NDArray[np.int64]
    fitness: float
    evaluations: int
    generations: int
    best_fitness_history: tuple[float, ...]
    best_cells_history: tuple[npt.NDArray[np.int64], ...]
    stopped_by: str
