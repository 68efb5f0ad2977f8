"""The genetic algorithm of the paper (Sec. IV-B, Alg. 1) with its Table II presets.

Per generation (Alg. 1)::

    NewPop = Pop
    TSize tournaments: each draws TSize members of Pop uniformly WITH replacement and takes the
        fittest (ties broken uniformly at random);
    each winner makes CSize children: Crossover (Alg. 3) with probability CrossP, else a copy;
    the new children are evaluated (a copy inherits its parent's cached fitness, so it is not
        re-evaluated; every crossover child is, even if it equals its parent);
    PopSelect: keep the PopSize fittest of Pop + children by a stable sort, so on ties older
        members (Pop before children, then in order) win; duplicates are kept, as published.
    Stop when the best fitness has repeated for K consecutive generations ("converged"), after
    GSize generations ("max_generations"), or when the Budget runs out between generations.

The initial population is PopSize random serial chains (all collinear, fitness -inf), as the
paper prescribes. Chromosomes are trees stored as (cells, parent), see :mod:`.tree_ops`.
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Integral, Real

import numpy as np

from modquad_opt.errors import SettingsError
from modquad_opt.model.fitness import evaluate_cells, FitnessModel

from .optimizer import Budget, OptimizerResult, Progress, ProgressCallback, StopReason, UNLIMITED
from .tree_ops import chain_population, crossover_children


@dataclass(frozen=True)
class GASettings:
    """Parameters of Alg. 1 (names of the paper's Table II in brackets).

    Attributes
    ----------
    pop_size : int
        Population kept each generation [PopSize], >= 1.
    generations : int
        Maximum number of generations [GSize], >= 1.
    tournament_size : int
        Tournaments per generation and members per tournament [TSize], >= 1.
    children : int
        Children per tournament winner [CSize], >= 1.
    crossover_probability : float
        Probability that a child is a crossover rather than a copy [CrossP], in [0, 1].
    patience : int
        Stop once the best fitness has repeated for this many generations [K], >= 1.
    """

    pop_size: int
    generations: int
    tournament_size: int
    children: int
    crossover_probability: float
    patience: int

    def __post_init__(self) -> None:
        for name in ("pop_size", "generations", "tournament_size", "children", "patience"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, Integral) or value < 1:
                raise SettingsError(f"GA setting {name} must be an integer >= 1, got {value!r}")
        p = self.crossover_probability
        if isinstance(p, bool) or not isinstance(p, Real) or not 0.0 <= float(p) <= 1.0:
            raise SettingsError(
                f"GA setting crossover_probability must be a number in [0, 1], got {p!r}"
            )


#: Table II of the paper.
GA1 = GASettings(
    pop_size=3000,
    generations=100,
    tournament_size=100,
    children=30,
    crossover_probability=0.95,
    patience=10,
)
GA2 = GASettings(
    pop_size=1000,
    generations=100,
    tournament_size=100,
    children=30,
    crossover_probability=0.95,
    patience=10,
)
PRESETS: dict[str, GASettings] = {"ga1": GA1, "ga2": GA2}


def tournament(fitness: np.ndarray, count: int, size: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``count`` tournament winners; each tournament draws ``size`` members
    uniformly with replacement and takes the fittest, ties broken uniformly at random.
    """
    entrants = rng.integers(0, fitness.shape[0], size=(count, size))
    scores = fitness[entrants]
    best = scores == scores.max(axis=1, keepdims=True)  # -inf ties with -inf
    pick = np.argmax(np.where(best, rng.random((count, size)), -1.0), axis=1)
    return entrants[np.arange(count), pick]


def run_ga(
    model: FitnessModel,
    settings: GASettings,
    rng: np.random.Generator,
    budget: Budget = UNLIMITED,
    progress: ProgressCallback | None = None,
) -> OptimizerResult:
    """Run Alg. 1 on the modules of ``model``.

    Returns the best layout of the final population (cells (n, 2), module 1 at (0, 0)), the
    best fitness and layout after every generation (entry 0: the initial population), the
    number of fitness evaluations made and why it stopped.
    """
    if not isinstance(settings, GASettings):
        raise SettingsError(f"run_ga needs GASettings, got {type(settings).__name__}")
    timer = budget.start()
    n = model.n
    pop = settings.pop_size
    n_children = settings.tournament_size * settings.children
    # Pop + children live in one pool (int32 halves the memory traffic); Pop is rows :pop,
    # sorted best first, and the children of a generation go to rows pop:.
    pool_cells = np.empty((pop + n_children, n, 2), dtype=np.int32)
    pool_parent = np.empty((pop + n_children, n), dtype=np.int32)
    pool_fit = np.empty(pop + n_children)
    cells, parent = chain_population(n, pop, rng)
    fit = evaluate_cells(cells, model).fitness
    evaluations = pop
    order = np.argsort(-fit, kind="stable")
    pool_cells[:pop], pool_parent[:pop], pool_fit[:pop] = cells[order], parent[order], fit[order]
    fit_history = [float(pool_fit[0])]
    cells_history = [pool_cells[0].astype(np.int64)]
    source = np.repeat(np.arange(settings.tournament_size), settings.children)
    stall = 0
    stopped_by = StopReason.MAX_GENERATIONS
    generation = 0
    while generation < settings.generations:
        reason = timer.exhausted()
        if reason is not None:
            stopped_by = reason
            break
        generation += 1
        winners = tournament(
            pool_fit[:pop], settings.tournament_size, settings.tournament_size, rng
        )
        crossed = np.flatnonzero(rng.random(n_children) < settings.crossover_probability)
        # Copies first (they keep the parent's cached fitness), then the crossover children.
        parents_of = winners[source]
        pool_cells[pop:] = pool_cells[parents_of]
        pool_parent[pop:] = pool_parent[parents_of]
        pool_fit[pop:] = pool_fit[parents_of]
        if crossed.size:
            new_cells, new_parent = crossover_children(
                pool_cells[winners], pool_parent[winners], source[crossed], rng
            )
            pool_cells[pop + crossed] = new_cells
            pool_parent[pop + crossed] = new_parent
            pool_fit[pop + crossed] = evaluate_cells(new_cells, model).fitness
            evaluations += crossed.size
        # PopSelect: stable truncation of Pop + children (ties: Pop first, then child order).
        keep = np.argsort(-pool_fit, kind="stable")[:pop]
        pool_cells[:pop] = pool_cells[keep]
        pool_parent[:pop] = pool_parent[keep]
        pool_fit[:pop] = pool_fit[keep]
        best = float(pool_fit[0])
        stall = stall + 1 if best == fit_history[-1] else 0
        fit_history.append(best)
        cells_history.append(pool_cells[0].astype(np.int64))
        if progress is not None:
            progress(Progress(generation, best, evaluations, timer.elapsed()))
        if stall >= settings.patience:
            stopped_by = StopReason.CONVERGED
            break
    return OptimizerResult(
        cells=pool_cells[0].astype(np.int64),
        fitness=float(pool_fit[0]),
        evaluations=int(evaluations),
        generations=generation,
        best_fitness_history=tuple(fit_history),
        best_cells_history=tuple(cells_history),
        stopped_by=stopped_by,
    )
