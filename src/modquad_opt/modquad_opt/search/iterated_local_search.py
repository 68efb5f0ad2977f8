"""The default structure optimizer (method ``default``): an iterated local search over grid
layouts with O(1) move deltas. Pieces: :mod:`.compact_layouts` (starts and restarts),
:mod:`.moment_sums` (scoring from sums), :mod:`.layout_neighbourhoods` (swaps and moves),
:mod:`modquad_opt.model.layout_graph` (which modules may move).

The fitness (``fitness.py``) of a layout depends only on ten raw moment sums of the cells,

    unit weight:  sum x, sum y, sum x^2, sum y^2, sum xy
    mass weight:  sum m x, sum m y, sum m x^2, sum m y^2, sum m xy       (cells, kg cells^2)

(the module inertias enter only through their layout-independent total). A neighbour of a layout
changes a few terms of these sums, so a whole neighbourhood is scored in one vectorised call of
``fitness.terms_from_moments`` without building any candidate layout:

* **swap** two modules of different mass between their cells (the cell set, hence every unit
  sum, is unchanged; O(n^2) pairs);
* **move** one module to a free cell on the perimeter, keeping the layout edge-connected: the
  module must not be an articulation point of the cell graph and the new cell must touch another
  module.

Each round first tries a **sorted re-assignment** (n >= 8): with the cell set fixed, to first
order a swap of modules i and j changes the fitness by (m_i - m_j) (h_j - h_i), h the gradient
of the fitness in the five mass-weighted sums dotted with the cell's (x, y, x^2, y^2, xy), so the
linearised best assignment puts the masses in the order of h; it is kept when it is exactly
better. One sort replaces the dozens of single swaps a fresh start needs, so a descent takes a
few milliseconds at n = 100 and many more restarts fit in a second; only when it does not
improve is the neighbourhood scanned.

Steepest ascent over both neighbourhoods runs first from the best of a few compact starts (the
n grid cells nearest to a centre, heaviest modules innermost: the fitness rewards a small
mass-weighted spread relative to the unit-weighted one). Every further descent starts, with
probability ``restart_probability``, from a randomised compact layout (random centre, aspect
ratio, orientation and noise), else from the best layout after a kick of ``kick_size`` random
swaps/moves; the best layout is kept (iterated local search with restarts). Below n = 50 kicks
alone mostly fall back into the same basin and restarts (probability 0.8) reach other near-disc
shapes, which is where the remaining gains are; from n = 50 on a restart costs a long descent and
lands in a basin no better than the best one's neighbours, so the search intensifies: restarts
with probability 0.2, and the kick grows with the descents since the last improvement (1, 2, 3,
4 times ``kick_size``, then again; issue 17: at n = 100 and 200 this halves the worst gap of 5
seeds in a fixed budget, measured on inventories other than the benchmark's). The run stops
after ``max_stall_descents`` descents without improvement. Removable modules (for moves) are
those that are not articulation points (``layout_graph.removable_modules``).

Hover constraint. The minimum-norm hover allocation ``f_i = a + b x_i + c y_i`` (see
``fitness.hover_thrusts_cells``) solves a 3x3 system whose matrix holds the unit sums and whose
right side holds the mass centre, so its margin is also scored per candidate from the sums. With
``hover_constraint`` on, layouts are ranked lexicographically: any hover-feasible layout beats
any infeasible one, infeasible ones by margin, feasible ones by fitness. If no feasible layout is
found :class:`InfeasibleHoverError` is raised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from modquad_opt.errors import InfeasibleHoverError, SettingsError
from modquad_opt.model.compact_layouts import compact_layout, random_compact_layout
from modquad_opt.model.fitness import (
    evaluate_cells,
    fitness_from_raw_sums,
    FitnessModel,
    hover_margins_cells,
)
from modquad_opt.model.moment_sums import margins_from_sums

from .layout_neighbourhoods import LayoutState
from .optimizer import Budget, OptimizerResult, Progress, ProgressCallback, StopReason, UNLIMITED

IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class LocalSearchSettings:
    """Settings of :func:`run_iterated_local_search`.

    Attributes
    ----------
    max_stall_descents : int
        Stop after this many descents in a row (each from a restart or a kick) that did not
        improve the best layout (default 20; >= 0; 0 = one steepest ascent from the compact start).
    restart_probability : float or None
        Probability that a descent starts from a fresh randomised compact layout rather than from
        a kick of the best layout (in [0, 1]; default None: 0.8 below n = 50, 0.2 from it).
    kick_size : int
        Random swaps/moves applied per kick (default 3; >= 1); from n = 50 on it is scaled by
        1, 2, 3, 4, 1, ... with the descents since the last improvement.
    max_rounds : int
        Hard cap on improvement rounds (one neighbourhood scan each; default 100000; >= 1).
    hover_constraint : bool
        Only return layouts whose minimum-norm hover thrusts stay within every module's
        max_thrust (default True; raises :class:`InfeasibleHoverError` if none is found).
    target_fitness : float or None
        Stop as soon as the best (feasible) fitness reaches this value (``stopped_by =
        "target"``); None (default) = no target.
    """

    max_stall_descents: int = 20
    restart_probability: float | None = None
    kick_size: int = 3
    max_rounds: int = 100_000
    hover_constraint: bool = True
    target_fitness: float | None = None

    def __post_init__(self) -> None:
        p = self.restart_probability
        if p is not None and (
            isinstance(p, bool)
            or not isinstance(p, (int, float, np.floating, np.integer))
            or not 0.0 <= p <= 1.0
        ):
            raise SettingsError(
                f"LocalSearchSettings.restart_probability must be in [0, 1], got {p!r}"
            )
        for name, low in (("max_stall_descents", 0), ("kick_size", 1), ("max_rounds", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise SettingsError(
                    f"LocalSearchSettings.{name} must be an integer >= {low}, got {value!r}"
                )
        if not isinstance(self.hover_constraint, (bool, np.bool_)):
            raise SettingsError(
                "LocalSearchSettings.hover_constraint must be a bool, "
                f"got {self.hover_constraint!r}"
            )
        if self.target_fitness is not None:
            target = self.target_fitness
            if (
                isinstance(target, bool)
                or not isinstance(target, (int, float, np.floating, np.integer))
                or np.isnan(target)
            ):
                raise SettingsError(
                    f"LocalSearchSettings.target_fitness must be a number or None, got {target!r}"
                )


# Relative improvement below which a step is treated as float noise (prevents cycling).
_REL_EPS = 1e-12
# Centres (cells) of the compact start layouts tried; the best is kept.
_START_CENTRES = ((0.0, 0.0), (0.5, 0.0), (0.5, 0.5), (0.25, 0.5))
_KICK_SWAP_P = 0.5
# From this n on the search intensifies (module docstring): restart probability and kicks.
_INTENSIFY_MIN_N = 50
_INTENSE_RESTART_P = 0.2
_GENTLE_RESTART_P = 0.8
_KICK_ESCALATION = 4
# Batched swaps (``_Search._batched``) from this many modules on.
_BATCH_MIN_N = 50
# At most n / _BATCH_DIVISOR swaps per batch.
_BATCH_DIVISOR = 10
# Sorted re-assignment (``_Search.reassign``) from this many modules on.
_REASSIGN_MIN_N = 8
# Mass-weighted sums (moment_sums columns) and the relative step of their central differences.
_MASS_COLUMNS = np.arange(5, 10)
_GRADIENT_STEP = 1e-6


class _Search:
    """Steepest ascent and kicks on one :class:`LayoutState`.

    Internal to :func:`run_iterated_local_search`.
    """

    def __init__(
        self, model: FitnessModel, settings: LocalSearchSettings, rng: np.random.Generator
    ) -> None:
        self.model = model
        self.constrained = bool(settings.hover_constraint)
        self.rng = rng
        masses = model.masses
        i, j = np.triu_indices(model.n, k=1)
        actuated = model.actuated
        # Swapping two modules of equal mass and actuation changes nothing.
        keep = (masses[i] != masses[j]) | (actuated[i] != actuated[j])
        self.pair_i, self.pair_j = i[keep], j[keep]
        self.actuated_index = np.flatnonzero(actuated)
        self.use_reassign = model.n >= _REASSIGN_MIN_N
        self.evaluations = 0

    def score(self, cells: IntArray) -> tuple[float, float]:
        """(fitness, hover margin N) of one layout by the reference vectorised functions."""
        fit = float(evaluate_cells(cells[None], self.model).fitness[0])
        margin = (
            float(hover_margins_cells(cells[None], self.model)[0]) if self.constrained else 0.0
        )
        return fit, margin

    def better(self, fit: float, margin: float, ref_fit: float, ref_margin: float) -> bool:
        """Lexicographic order: feasible beats infeasible; then fitness (margin if infeasible)."""
        if self.constrained:
            feasible, ref_feasible = margin >= 0.0, ref_margin >= 0.0
            if feasible != ref_feasible:
                return feasible
            if not feasible:
                return margin > ref_margin + _REL_EPS * max(1.0, abs(ref_margin))
        return fit > ref_fit + _REL_EPS * max(1.0, abs(ref_fit))

    def reassign(self, layout: LayoutState, fit: float, margin: float) -> IntArray | None:
        """The layout's cells with the actuated modules re-assigned by mass along the fitness
        gradient (heaviest to the cell of largest gain), if that is exactly better, else None.

        With the cell set fixed the fitness depends on the five mass-weighted sums; to first
        order a swap of i and j changes it by (m_i - m_j) (h_j - h_i), h = phi(cell) . grad
        with phi = (x, y, x^2, y^2, xy), so the best assignment of the linearised problem sorts
        masses by h (rearrangement inequality). One sort replaces the many single swaps a
        steepest ascent needs from a fresh start; the exact re-score keeps it a descent.
        Passive modules keep their cells (a swap with one would change the unit sums).
        """
        actuated = self.actuated_index
        if actuated.size < 2:
            return None
        base = layout.sums
        probes = np.repeat(base[None], 2 * _MASS_COLUMNS.size, axis=0)
        steps = _GRADIENT_STEP * np.maximum(1.0, np.abs(base[_MASS_COLUMNS]))
        rows = np.arange(_MASS_COLUMNS.size)
        probes[2 * rows, _MASS_COLUMNS] += steps
        probes[2 * rows + 1, _MASS_COLUMNS] -= steps
        collinear = np.zeros(probes.shape[0], dtype=bool)
        values = fitness_from_raw_sums(probes, self.model, collinear).fitness
        self.evaluations += probes.shape[0]
        if not np.all(np.isfinite(values)):
            return None
        gradient = (values[0::2] - values[1::2]) / (2.0 * steps)
        cells = layout.cells
        x = cells[actuated, 0].astype(np.float64)
        y = cells[actuated, 1].astype(np.float64)
        gain = np.stack([x, y, x * x, y * y, x * y], axis=1) @ gradient
        # Ties (equal gain or mass) broken by index, so the result is deterministic.
        by_gain = actuated[np.lexsort((actuated, -gain))]
        by_mass = actuated[np.lexsort((actuated, -self.model.masses[actuated]))]
        new_cells = cells.copy()
        new_cells[by_mass] = cells[by_gain]
        if np.array_equal(new_cells, cells):
            return None
        new_fit, new_margin = self.score(new_cells)
        self.evaluations += 1
        if self.better(new_fit, new_margin, fit, margin):
            return new_cells
        return None

    def step(self, layout: LayoutState, fit: float, margin: float) -> IntArray | None:
        """One steepest-ascent step: the best improving neighbour's cells, or None at a local
        optimum (a sorted re-assignment first, when it improves).
        """
        if self.use_reassign:
            sorted_cells = self.reassign(layout, fit, margin)
            if sorted_cells is not None:
                return sorted_cells
        cells = layout.cells
        collinear_now = bool(np.ptp(cells[:, 0]) == 0 or np.ptp(cells[:, 1]) == 0)
        swap_sums = layout.swaps(self.pair_i, self.pair_j)
        module, target, move_sums, move_collinear = layout.moves()
        n_swap = swap_sums.shape[0]
        sums = np.concatenate([swap_sums, move_sums])
        collinear = np.concatenate([np.full(n_swap, collinear_now), move_collinear])
        cand_fit = fitness_from_raw_sums(sums, self.model, collinear).fitness
        self.evaluations += sums.shape[0]
        feasible_now = margin >= 0.0 or not self.constrained
        threshold = fit + _REL_EPS * max(1.0, abs(fit)) if np.isfinite(fit) else -np.inf
        if feasible_now:
            pick = (
                np.flatnonzero(cand_fit > threshold)
                if np.isfinite(threshold)
                else np.flatnonzero(np.isfinite(cand_fit))
            )
            if pick.size == 0:
                return None
            pick = pick[np.argsort(-cand_fit[pick], kind="stable")]
            if self.constrained:
                margins = self._margins(layout, pick, n_swap, sums, module, target)
                ok = np.flatnonzero(margins >= 0.0)
                if ok.size == 0:
                    return None
                pick = pick[ok]
            best = self._cells_of(layout, int(pick[0]), n_swap, module, target)
            return self._batched(layout, pick, n_swap, best, float(cand_fit[pick[0]]))
        # Infeasible under the constraint: the best feasible neighbour, else the largest margin.
        everyone = np.arange(sums.shape[0])
        margins = self._margins(layout, everyone, n_swap, sums, module, target)
        feasible = np.flatnonzero(margins >= 0.0)
        if feasible.size:
            chosen = int(feasible[np.argmax(cand_fit[feasible])])
        else:
            chosen = int(np.argmax(margins))
            if not margins[chosen] > margin + _REL_EPS * max(1.0, abs(margin)):
                return None
        return self._cells_of(layout, chosen, n_swap, module, target)

    def _batched(
        self,
        layout: LayoutState,
        pick: IntArray,
        n_swap: int,
        best: IntArray,
        best_fit: float,
    ) -> IntArray:
        """Large layouts: apply the best improving swaps of disjoint modules at once (up to
        n / _BATCH_DIVISOR of them) when that beats the single best step (checked exactly, hover
        included).

        Swaps keep the cell set, so the layout stays connected; the first descents from a compact
        start then take a fraction of the rounds. Below ``_BATCH_MIN_N`` modules one step per
        round is kept (the search is fast there and its published figures unchanged).
        """
        limit = self.model.n // _BATCH_DIVISOR
        if self.model.n < _BATCH_MIN_N or limit < 2:
            return best
        used: set[int] = set()
        cells = layout.cells.copy()
        count = 0
        for k in pick[pick < n_swap]:
            i, j = int(self.pair_i[k]), int(self.pair_j[k])
            if i in used or j in used:
                continue
            cells[[i, j]] = cells[[j, i]]
            used.update((i, j))
            count += 1
            if count >= limit:
                break
        if count < 2:
            return best
        fit, margin = self.score(cells)
        if (margin >= 0.0 or not self.constrained) and fit > best_fit:
            return cells
        return best

    def _margins(
        self,
        layout: LayoutState,
        pick: np.ndarray,
        n_swap: int,
        sums: np.ndarray,
        module: np.ndarray,
        target: np.ndarray,
    ) -> np.ndarray:
        is_swap = pick < n_swap
        out = np.empty(pick.shape[0])
        if np.any(is_swap):
            k = pick[is_swap]
            x, y = layout.coords_after_swaps(self.pair_i[k], self.pair_j[k])
            out[is_swap] = margins_from_sums(sums[k], x, y, self.model)
        if np.any(~is_swap):
            k = pick[~is_swap]
            x, y = layout.coords_after_moves(module[k - n_swap], target[k - n_swap])
            out[~is_swap] = margins_from_sums(sums[k], x, y, self.model)
        return out

    def _cells_of(
        self, layout: LayoutState, k: int, n_swap: int, module: np.ndarray, target: np.ndarray
    ) -> IntArray:
        cells = layout.cells.copy()
        if k < n_swap:
            i, j = self.pair_i[k], self.pair_j[k]
            cells[[i, j]] = cells[[j, i]]
        else:
            cells[module[k - n_swap]] = target[k - n_swap]
        return cells

    def kick(self, layout: LayoutState, size: int) -> IntArray:
        """``size`` random swaps / connectivity-preserving moves (each kind with probability
        1/2; moves only when the sorted re-assignment is on).
        """
        for _ in range(size):
            cells = layout.cells.copy()
            # With the sorted re-assignment a random swap is undone at once: kick the shape.
            swap_p = 0.0 if self.use_reassign else _KICK_SWAP_P
            if self.pair_i.size and self.rng.random() < swap_p:
                k = int(self.rng.integers(self.pair_i.size))
                i, j = self.pair_i[k], self.pair_j[k]
                cells[[i, j]] = cells[[j, i]]
            else:
                module, target, _, _ = layout.moves()
                if module.size == 0:
                    continue
                k = int(self.rng.integers(module.size))
                cells[module[k]] = target[k]
            layout.set(cells)
        return layout.cells


def run_iterated_local_search(
    model: FitnessModel,
    settings: LocalSearchSettings,
    rng: np.random.Generator,
    budget: Budget = UNLIMITED,
    progress: ProgressCallback | None = None,
) -> OptimizerResult:
    """Optimize a flight structure by iterated steepest-ascent local search (module docstring).

    Parameters
    ----------
    model : FitnessModel
        Modules and fitness weights.
    settings : LocalSearchSettings
    rng : numpy Generator
        Drives the kicks only; the same seed gives the same result.
    budget : Budget
        Started at the call; checked once per improvement round.
    progress : callable or None
        Called with a :class:`Progress` after every round.

    Returns
    -------
    OptimizerResult
        ``generations`` counts improvement rounds (one sorted re-assignment or one
        neighbourhood scan each); entries of ``best_cells_history`` are shared between rounds
        where the best layout did not change (read them, do not write them);
        ``best_fitness_history[0]`` is the start layout's fitness, then one entry per round
        (-inf while no hover-feasible layout is known under the constraint).

    Raises
    ------
    InfeasibleHoverError
        With ``hover_constraint`` on, when no layout found can hover within the modules' max
        thrust.
    """
    if not isinstance(settings, LocalSearchSettings):
        raise SettingsError(
            f"run_iterated_local_search needs LocalSearchSettings, got {type(settings).__name__}"
        )
    timer = budget.start()
    search = _Search(model, settings, rng)
    intensify = model.n >= _INTENSIFY_MIN_N
    restart_probability = settings.restart_probability
    if restart_probability is None:
        restart_probability = _INTENSE_RESTART_P if intensify else _GENTLE_RESTART_P
    starts = [compact_layout(model.masses, c) for c in _START_CENTRES]
    scored = [search.score(c) for c in starts]
    best_k = 0
    for k in range(1, len(starts)):
        if search.better(*scored[k], *scored[best_k]):
            best_k = k
    best_cells = starts[best_k]
    best_fit, best_margin = scored[best_k]
    search.evaluations += len(starts)

    def reported(fit: float, margin: float) -> float:
        return fit if (margin >= 0.0 or not search.constrained) else -np.inf

    history = [reported(best_fit, best_margin)]
    cells_history = [best_cells.copy()]
    target = settings.target_fitness
    layout = LayoutState(best_cells, model)
    cur_fit, cur_margin = best_fit, best_margin
    rounds = 0
    stall = 0
    stopped_by = StopReason.CONVERGED

    def reached() -> bool:
        return target is not None and reported(best_fit, best_margin) >= target

    while True:
        if reached():
            stopped_by = StopReason.TARGET
            break
        reason = timer.exhausted()
        if reason is not None:
            stopped_by = reason
            break
        if rounds >= settings.max_rounds:
            stopped_by = StopReason.MAX_GENERATIONS
            break
        rounds += 1
        nxt = search.step(layout, cur_fit, cur_margin)
        if nxt is not None:
            layout.set(nxt)
            cur_fit, cur_margin = search.score(nxt)
            if search.better(cur_fit, cur_margin, best_fit, best_margin):
                best_cells, best_fit, best_margin = nxt.copy(), cur_fit, cur_margin
                stall = 0
        else:
            # Local optimum: keep it if at least as good as the incumbent, then restart or kick.
            if not search.better(best_fit, best_margin, cur_fit, cur_margin):
                best_cells, best_fit, best_margin = layout.cells.copy(), cur_fit, cur_margin
            if stall >= settings.max_stall_descents:
                stopped_by = StopReason.CONVERGED
                history.append(reported(best_fit, best_margin))
                cells_history.append(best_cells)
                break
            stall += 1
            if rng.random() < restart_probability:
                layout.set(random_compact_layout(model.masses, rng))
            else:
                layout.set(best_cells)
                scale = 1 + (stall - 1) % _KICK_ESCALATION if intensify else 1
                search.kick(layout, settings.kick_size * scale)
            cur_fit, cur_margin = search.score(layout.cells)
        history.append(reported(best_fit, best_margin))
        cells_history.append(best_cells)
        if progress is not None:
            progress(Progress(rounds, history[-1], search.evaluations, timer.elapsed()))

    if search.constrained and best_margin < 0.0:
        raise InfeasibleHoverError(
            "no layout found whose minimum-norm hover thrusts stay within the modules' "
            "max thrust "
            f"(best margin {best_margin:.3g} N); add thrust, remove heavy modules, or set "
            f"hover_constraint=False",
            best_cells,
            best_margin,
        )
    return OptimizerResult(
        cells=best_cells.copy(),
        fitness=best_fit,
        evaluations=search.evaluations,
        generations=rounds,
        best_fitness_history=tuple(history),
        best_cells_history=tuple(cells_history),
        stopped_by=stopped_by,
    )
