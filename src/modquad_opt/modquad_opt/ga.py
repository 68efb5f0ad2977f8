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

import time
from dataclasses import dataclass
from numbers import Integral, Real

import numpy as np

from .errors import SettingsError
from .fitness import FitnessModel, evaluate_cells
from .optimizer import Budget, OptimizerResult, Progress, ProgressCallback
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
            raise SettingsError(f"GA setting crossover_probability must be a number in [0, 1], got {p!r}")


#: Table II of the paper.
GA1 = GASettings(pop_size=3000, generations=100, tournament_size=100, children=30, crossover_probability=0.95, patience=10)
GA2 = GASettings(pop_size=1000, generations=100, tournament_size=100, children=30, crossover_probability=0.95, patience=10)
PRESETS: dict[str, GASettings] = {"ga1": GA1, "ga2": GA2}


def tournament(fitness: np.ndarray, count: int, size: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``count`` tournament winners; each tournament draws ``size`` members
    uniformly with replacement and takes the fittest, ties broken uniformly at random."""
    entrants = rng.integers(0, fitness.shape[0], size=(count, size))
    scores = fitness[entrants]
    best = scores == scores.max(axis=1, keepdims=True)  # -inf ties with -inf
    pick = np.argmax(np.where(best, rng.random((count, size)), -1.0), axis=1)
    return entrants[np.arange(count), pick]


def run_ga(
    model: FitnessModel,
    settings: GASettings,
    rng: np.random.Generator,
    budget: Budget = Budget(),
    progress: ProgressCallback | None = None,
) -> OptimizerResult:
    """Run Alg. 1 on the modules of ``model``.

    Returns the best layout of the final population (cells (n, 2), module 1 at (0, 0)), the
    best fitness and layout after every generation (entry 0: the initial population), the
    number of fitness evaluations made and why it stopped.
    """
    if not isinstance(settings, GASettings):
        raise SettingsError(f"run_ga needs GASettings, got {type(settings).__name__}")
    start = time.perf_counter()
    n = model.n
    cells, parent = chain_population(n, settings.pop_size, rng)
    fit = evaluate_cells(cells, model).fitness
    evaluations = settings.pop_size
    order = np.argsort(-fit, kind="stable")
    cells, parent, fit = cells[order], parent[order], fit[order]
    fit_history = [float(fit[0])]
    cells_history = [cells[0].copy()]
    n_children = settings.tournament_size * settings.children
    stall = 0
    stopped_by = "max_generations"
    generation = 0
    while generation < settings.generations:
        reason = budget.exhausted()
        if reason is not None:
            stopped_by = reason
            break
        generation += 1
        winners = tournament(fit, settings.tournament_size, settings.tournament_size, rng)
        source = np.repeat(np.arange(settings.tournament_size), settings.children)
        crossed = np.flatnonzero(rng.random(n_children) < settings.crossover_probability)
        child_cells = cells[winners[source]]
        child_parent = parent[winners[source]]
        child_fit = fit[winners[source]]
        if crossed.size:
            new_cells, new_parent = crossover_children(cells[winners], parent[winners], source[crossed], rng)
            child_cells[crossed] = new_cells
            child_parent[crossed] = new_parent
            child_fit[crossed] = evaluate_cells(new_cells, model).fitness
            evaluations += crossed.size
        # PopSelect: stable truncation of Pop + children.
        all_fit = np.concatenate([fit, child_fit])
        keep = np.argsort(-all_fit, kind="stable")[: settings.pop_size]
        cells = np.concatenate([cells, child_cells])[keep]
        parent = np.concatenate([parent, child_parent])[keep]
        fit = all_fit[keep]
        best = float(fit[0])
        stall = stall + 1 if best == fit_history[-1] else 0
        fit_history.append(best)
        cells_history.append(cells[0].copy())
        if progress is not None:
            progress(Progress(generation, best, evaluations, time.perf_counter() - start))
        if stall >= settings.patience:
            stopped_by = "converged"
            break
    return OptimizerResult(
        cells=cells[0].copy(),
        fitness=float(fit[0]),
        evaluations=int(evaluations),
        generations=generation,
        best_fitness_history=tuple(fit_history),
        best_cells_history=tuple(cells_history),
        stopped_by=stopped_by,
    )
