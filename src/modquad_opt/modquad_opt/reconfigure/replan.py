"""Re-planning from a flying layout: fitness against the number of modules that must move.

Definitions (issue 11; the frame of the current structure is kept, modules keep their
orientation, so a layout is compared as it would be built):

* **common** modules are in both the current structure and the new inventory (matched by id);
  **new** ones only in the inventory (docked, counted apart, never moves); **removed** ones only
  in the current structure (dropped).
* **moves** of a layout = the number of common modules whose cell differs from their current one
  under the best single grid translation of the layout. The fitness does not change under a
  translation, so the search works in the current frame with the translation fixed at zero: a
  layout with k moves under some translation has k moves at zero once translated, and the same
  fitness. Only the from-scratch optimum, which knows nothing of the current layout, is also
  compared through its mirror images (reflections in x, y and the half turn keep the fitness).
* a **passive** module (max_thrust 0, a dead module carried as payload) cannot move by itself:
  a common passive module keeps its cell; its mass and inertia count, its thrust does not
  (``fitness``). A new module cannot be passive here (it could not fly in to dock).

Search. For each budget K = K0, K0 + 1, ... the best layout with at most K moves is found by an
iterated steepest ascent over two neighbourhoods scored from the raw moment sums
(``fitness.fitness_from_raw_sums``): *relocate* one module that is not an articulation point to
a free cell beside another module, and *swap* two modules; only candidates with at most K moves
are scored. The search for K starts from the best layout for K - 1 (so the front is monotone)
and from the from-scratch optimum when its best image has at most K moves, then kicks the best
layout (a few random moves) ``stall_kicks`` times. Ties in fitness go to fewer moves. K0 is the
fewest moves of any connected layout found by the start construction: the current cells, minus
removed modules, with the parts cut off from the main part relocated (they must move) and the
new modules docked greedily. With the hover constraint, only layouts whose minimum-norm hover
allocation stays within every actuated module's max thrust are returned.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from modquad_common.errors import ModquadError
from modquad_common.inventory import Module, validate_modules
from modquad_common.limits import check_lambda, check_time_limit
from modquad_common.structure import FlightStructure
from modquad_opt.errors import SettingsError
from modquad_opt.model.fitness import (
    DEFAULT_LAMBDA1,
    DEFAULT_LAMBDA2,
    evaluate_cells,
    fitness_from_raw_sums,
    FitnessModel,
    hover_margins_cells,
)
from modquad_opt.model.layout_graph import (
    as_cells,
    Cell,
    components,
    free_border,
)
from modquad_opt.model.moment_sums import N_SUMS
from modquad_opt.search.layout_neighbourhoods import LayoutState
from modquad_opt.search.optimizer import Budget, BudgetTimer, Clock

from .docking import Deadline, docking_sequence, DockingSequence, DockingSequenceError
from .replan_exact import exact_front, EXACT_MAX_MODULES

if TYPE_CHECKING:
    from modquad_opt.search.optimizer import Progress

IntArray = npt.NDArray[np.int64]

#: Relative fitness difference below which two layouts count as equally fit (then fewer moves win).
_REL_EPS = 1e-12
#: Candidates whose hover margin is computed per batch while looking for a feasible best one.
_MARGIN_BATCH = 64
#: Mirror images of a layout that keep its fitness (cells (x, y) -> (sx x, sy y)).
_MIRRORS = ((1, 1), (-1, 1), (1, -1), (-1, -1))


class ReconfigurationError(ModquadError):
    """The current structure and the new inventory cannot be re-planned (e.g. a new passive
    module, or no hover-feasible layout within the move budget).
    """


@dataclass(frozen=True)
class ReconfigureSettings:
    """Settings of :func:`reconfigure`.

    Attributes
    ----------
    max_moves : int or None
        Largest number of moved modules of the chosen layout; None = unlimited.
    pareto : bool
        Compute the whole front K = K0 .. the from-scratch optimum's moves (the search for a
        given K visits the smaller budgets anyway; this only adds the larger ones).
    lambda1, lambda2 : float
        Fitness weights; the module size is the current structure's.
    hover_constraint : bool
        Return only hover-feasible layouts (default True).
    stall_kicks : int
        Kicks without improvement after which the search for one K stops (>= 0).
    kick_size : int
        Random relocations per kick (>= 1).
    time_limit : float
        s, 0 = none; on expiry the front computed so far is returned.
    exact_max_modules : int
        Inventories of at most this many modules are enumerated exactly (``replan_exact``;
        default :data:`~modquad_opt.reconfigure.replan_exact.EXACT_MAX_MODULES`; 0 = always
        search).
    """

    max_moves: int | None = None
    pareto: bool = True
    lambda1: float = DEFAULT_LAMBDA1
    lambda2: float = DEFAULT_LAMBDA2
    hover_constraint: bool = True
    stall_kicks: int = 6
    kick_size: int = 2
    time_limit: float = 0.0
    exact_max_modules: int = EXACT_MAX_MODULES

    def __post_init__(self) -> None:
        if self.max_moves is not None and (
            isinstance(self.max_moves, bool) or int(self.max_moves) < 0
        ):
            raise SettingsError(
                f"max_moves must be >= 0 or None (unlimited), got {self.max_moves!r}"
            )
        for name, low in (("stall_kicks", 0), ("kick_size", 1), ("exact_max_modules", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise SettingsError(
                    f"ReconfigureSettings.{name} must be an integer >= {low}, got {value!r}"
                )
        # the shared ranges (modquad_common.limits): a bool, nan or out-of-range number refused
        check_lambda(self.lambda1, "lambda1", SettingsError)
        check_lambda(self.lambda2, "lambda2", SettingsError)
        check_time_limit(self.time_limit, "time_limit", SettingsError)


@dataclass(frozen=True, eq=False)
class FrontPoint:
    """The best layout found with at most ``max_moves`` moves.

    ``cells`` (n, 2) are in the current structure's frame, rows in the new inventory's order;
    ``moves`` is what it really uses (<= max_moves); ``hover_margin`` in N.
    """

    max_moves: int
    moves: int
    fitness: float
    hover_margin: float
    cells: IntArray


@dataclass(frozen=True, eq=False)
class Reconfiguration:
    """Outcome of :func:`reconfigure`.

    Attributes
    ----------
    modules : tuple[Module, ...]
        The new inventory (row order of every ``cells``).
    current : FlightStructure
        The structure re-planned from (its cells define the frame).
    chosen : FrontPoint
        The layout for ``settings.max_moves`` (unlimited: the best, with the fewest moves).
    front : tuple[FrontPoint, ...]
        The Pareto front: strictly better fitness with each extra move, fewest moves first.
    scratch : FrontPoint
        The from-scratch optimum (default optimizer on the new inventory, refined), aligned to the
        current layout by its best mirror image and translation; ``max_moves`` = its moves. With
        passive modules (which cannot move) it is the best layout found that keeps them in place
        (the best front point; for n <= 7 the best of the exact enumeration).
    common_ids, new_ids, removed_ids, passive_ids : tuple[str, ...]
    sequence : DockingSequence
        The single-module steps from the current layout to ``chosen`` (``docking``).
    wall_time : float
        s.
    stopped_by : str
        "complete" or "time_limit".
    evaluations : int
        Layouts scored (fitness evaluations), the from-scratch optimizer's included.
    """

    modules: tuple[Module, ...]
    current: FlightStructure
    chosen: FrontPoint
    front: tuple[FrontPoint, ...]
    scratch: FrontPoint
    common_ids: tuple[str, ...]
    new_ids: tuple[str, ...]
    removed_ids: tuple[str, ...]
    passive_ids: tuple[str, ...]
    sequence: DockingSequence
    settings: ReconfigureSettings = field(repr=False)
    wall_time: float = 0.0
    stopped_by: str = "complete"
    evaluations: int = 0

    def moved_ids(self, point: FrontPoint | None = None) -> tuple[str, ...]:
        """Ids of the common modules that the layout of ``point`` (default: chosen) moves."""
        point = point or self.chosen
        problem_anchor = {
            m.id: c
            for m, c in zip(self.current.modules, as_cells(self.current.cells), strict=False)
        }
        return tuple(
            m.id
            for m, c in zip(self.modules, as_cells(point.cells), strict=False)
            if m.id in problem_anchor and problem_anchor[m.id] != c
        )


# ---------------------------------------------------------------------------------------------
# The problem in arrays.


class _EvaluationCount:
    """Layouts scored so far (fitness evaluations), shared by every view of one problem."""

    def __init__(self) -> None:
        self.count = 0

    def add(self, layouts: int) -> None:
        self.count += int(layouts)


@dataclass(frozen=True, eq=False)
class _Problem:
    model: FitnessModel
    anchor: IntArray  # (n, 2) current cell of each common module (0 for new ones)
    common: npt.NDArray[np.bool_]  # (n,)
    fixed: npt.NDArray[np.bool_]  # (n,) common passive modules: they keep their cell
    hover_constraint: bool
    evaluations: _EvaluationCount = field(default_factory=_EvaluationCount)

    @property
    def n(self) -> int:
        return self.model.n

    def moves(self, cells: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """Moves at zero translation of layouts (..., n, 2) -> (...,)."""
        away = np.any(np.asarray(cells) != self.anchor, axis=-1) & self.common
        return np.count_nonzero(away, axis=-1)

    def best_alignment(self, cells: IntArray, mirrors: bool) -> tuple[int, IntArray]:
        """Fewest moves of ``cells`` over grid translations (and mirror images) and that image.

        With fixed (passive) modules at their cells only the zero translation keeps them.
        """
        best: tuple[int, IntArray] | None = None
        if np.any(self.fixed) and not mirrors:
            return int(self.moves(cells)), cells
        for sx, sy in _MIRRORS if mirrors else _MIRRORS[:1]:
            image = cells * np.array([sx, sy], dtype=np.int64)
            shifts: list[IntArray] | IntArray
            if not np.any(self.common):
                shifts = [image.min(axis=0) * 0]
            else:
                shifts = np.unique(self.anchor[self.common] - image[self.common], axis=0)
            for shift in shifts:
                moved = image + shift
                count = int(self.moves(moved))
                if best is None or count < best[0]:
                    best = (count, moved)
        assert best is not None
        return best


def _build_problem(
    current: FlightStructure, modules: tuple[Module, ...], settings: ReconfigureSettings
) -> tuple:
    where = {m.id: k for k, m in enumerate(current.modules)}
    new_ids = tuple(m.id for m in modules if m.id not in where)
    passive_new = [m.id for m in modules if m.id not in where and m.passive]
    if passive_new:
        raise ReconfigurationError(
            f"new module(s) {', '.join(passive_new)} are passive (max_thrust 0): a passive module "
            "cannot fly in to dock; plan from scratch to build with it on the ground"
        )
    wanted = {m.id for m in modules}
    removed_ids = tuple(m.id for m in current.modules if m.id not in wanted)
    common = np.array([m.id in where for m in modules])
    anchor = np.zeros((len(modules), 2), dtype=np.int64)
    for k, m in enumerate(modules):
        if m.id in where:
            anchor[k] = current.cells[where[m.id]]
    fixed = common & np.array([m.passive for m in modules])
    model = FitnessModel.from_modules(
        modules, current.module_size, settings.lambda1, settings.lambda2
    )
    problem = _Problem(model, anchor, common, fixed, bool(settings.hover_constraint))
    common_ids = tuple(m.id for m in modules if m.id in where)
    passive_ids = tuple(m.id for m in modules if m.passive)
    return problem, common_ids, new_ids, removed_ids, passive_ids


# ---------------------------------------------------------------------------------------------
# Scoring.


@dataclass
class _Scored:
    cells: IntArray
    fitness: float
    margin: float
    moves: int


def _score(problem: _Problem, cells: IntArray) -> _Scored:
    problem.evaluations.add(1)
    fit = float(evaluate_cells(cells[None], problem.model).fitness[0])
    margin = float(hover_margins_cells(cells[None], problem.model)[0])
    return _Scored(cells.copy(), fit, margin, int(problem.moves(cells)))


def _better(problem: _Problem, a: _Scored, b: _Scored) -> bool:
    """Is ``a`` better than ``b``: feasible first, then fitness, then fewer moves."""
    if problem.hover_constraint:
        fa, fb = a.margin >= 0.0, b.margin >= 0.0
        if fa != fb:
            return fa
        if not fa:
            return a.margin > b.margin + 1e-9
    if not np.isfinite(a.fitness) and not np.isfinite(b.fitness):
        return a.moves < b.moves
    tolerance = _REL_EPS * max(1.0, abs(b.fitness)) if np.isfinite(b.fitness) else 0.0
    if a.fitness > b.fitness + tolerance:
        return True
    return a.fitness >= b.fitness - tolerance and a.moves < b.moves


class _Neighbourhood:
    """Relocations and swaps of one layout within a move budget: the local search's
    neighbourhoods (:class:`~modquad_opt.search.layout_neighbourhoods.LayoutState`, scored from
    raw moment sums) without the fixed (passive common) modules, each with its move count.
    """

    def __init__(self, problem: _Problem, cells: IntArray, budget: int) -> None:
        self.problem = problem
        self.cells = cells
        n = problem.n
        state = LayoutState(cells, problem.model)
        module, target, rel_sums, _ = state.moves()
        free_mask = ~problem.fixed
        movable = free_mask[module]
        module, target, rel_sums = module[movable], target[movable], rel_sums[movable]
        pair_i, pair_j = np.triu_indices(n, k=1)
        keep = free_mask[pair_i] & free_mask[pair_j]
        pair_i, pair_j = pair_i[keep], pair_j[keep]
        # Moves after each candidate, from the per-module "away from anchor" flags.
        away = (np.any(cells != problem.anchor, axis=1) & problem.common).astype(np.int64)
        total = int(away.sum())
        anchor, common = problem.anchor, problem.common
        rel_away = np.any(target != anchor[module], axis=1) & common[module]
        rel_moves = total - away[module] + rel_away
        i_away = np.any(cells[pair_j] != anchor[pair_i], axis=1) & common[pair_i]
        j_away = np.any(cells[pair_i] != anchor[pair_j], axis=1) & common[pair_j]
        swap_moves = total - away[pair_i] - away[pair_j] + i_away + j_away
        ok_rel = rel_moves <= budget
        ok_swap = swap_moves <= budget
        self.rel_module, self.rel_target = module[ok_rel], target[ok_rel]
        self.rel_moves = rel_moves[ok_rel]
        self.pair_i, self.pair_j = pair_i[ok_swap], pair_j[ok_swap]
        self.swap_moves = swap_moves[ok_swap]
        self.sums = np.concatenate(
            [rel_sums[ok_rel], state.swaps(self.pair_i, self.pair_j)]
        ).reshape(-1, N_SUMS)

    @property
    def size(self) -> int:
        return int(self.rel_module.size + self.pair_i.size)

    def fitness(self) -> np.ndarray:
        """Fitness of every candidate (relocations first, then swaps)."""
        self.problem.evaluations.add(self.sums.shape[0])
        if not self.sums.size:
            return np.empty(0)
        return fitness_from_raw_sums(self.sums, self.problem.model).fitness

    def moves(self) -> np.ndarray:
        return np.concatenate([self.rel_moves, self.swap_moves]).astype(np.int64)

    def layouts(self, picks: np.ndarray) -> IntArray:
        """Cells (P, n, 2) of the candidates ``picks`` (indices into fitness())."""
        out = np.repeat(self.cells[None], picks.size, axis=0)
        n_rel = self.rel_module.size
        for row, k in enumerate(picks):
            if k < n_rel:
                out[row, self.rel_module[k]] = self.rel_target[k]
            else:
                a, b = self.pair_i[k - n_rel], self.pair_j[k - n_rel]
                out[row, [a, b]] = out[row, [b, a]]
        return out


def _step(problem: _Problem, state: _Scored, budget: int) -> _Scored | None:
    """The best improving neighbour of ``state`` within ``budget`` moves, or None."""
    hood = _Neighbourhood(problem, state.cells, budget)
    if hood.size == 0:
        return None
    fit = hood.fitness()
    moves = hood.moves()
    feasible_now = state.margin >= 0.0 or not problem.hover_constraint
    if feasible_now:
        tol = _REL_EPS * max(1.0, abs(state.fitness)) if np.isfinite(state.fitness) else 0.0
        if np.isfinite(state.fitness):
            better = (fit > state.fitness + tol) | (
                (fit >= state.fitness - tol) & (moves < state.moves)
            )
        else:
            better = np.isfinite(fit) | (moves < state.moves)
        picks = np.flatnonzero(better)
        if picks.size == 0:
            return None
        picks = picks[np.lexsort((moves[picks], -fit[picks]))]
        if not problem.hover_constraint:
            k = int(picks[0])
            cells = hood.layouts(np.array([k]))[0]
            return _Scored(cells, float(fit[k]), state.margin, int(moves[k]))
        for start in range(0, picks.size, _MARGIN_BATCH):
            chunk = picks[start : start + _MARGIN_BATCH]
            layouts = hood.layouts(chunk)
            margins = hover_margins_cells(layouts, problem.model)
            ok = np.flatnonzero(margins >= 0.0)
            if ok.size:
                k = int(ok[0])
                return _Scored(
                    layouts[k], float(fit[chunk[k]]), float(margins[k]), int(moves[chunk[k]])
                )
        return None
    # Infeasible: the fittest feasible neighbour, else the one with the largest margin.
    everyone = np.arange(hood.size)
    layouts = hood.layouts(everyone)
    margins = hover_margins_cells(layouts, problem.model)
    feasible = np.flatnonzero(margins >= 0.0)
    if feasible.size:
        k = int(feasible[np.argmax(fit[feasible])])
    else:
        k = int(np.argmax(margins))
        if not margins[k] > state.margin + 1e-9:
            return None
    return _Scored(layouts[k], float(fit[k]), float(margins[k]), int(moves[k]))


def _descend(
    problem: _Problem,
    state: _Scored,
    budget: int,
    deadline: Deadline = None,
    max_rounds: int = 10_000,
) -> _Scored:
    for _ in range(max_rounds):
        if deadline is not None and deadline():
            break
        nxt = _step(problem, state, budget)
        if nxt is None:
            break
        state = nxt
    return state


def _kick(
    problem: _Problem, state: _Scored, budget: int, size: int, rng: np.random.Generator
) -> _Scored:
    cells = state.cells.copy()
    for _ in range(size):
        hood = _Neighbourhood(problem, cells, budget)
        count = hood.rel_module.size
        if count == 0:
            break
        k = int(rng.integers(count))
        cells = hood.layouts(np.array([k]))[0]
    return _score(problem, cells)


def _search(
    problem: _Problem,
    seeds: Sequence[_Scored],
    budget: int,
    settings: ReconfigureSettings,
    rng: np.random.Generator,
    deadline: Deadline = None,
) -> _Scored:
    """Iterated steepest ascent within ``budget`` moves from the best of ``seeds`` (the best so
    far once ``deadline()`` is True).
    """
    best: _Scored | None = None
    for seed in seeds:
        result = _descend(problem, seed, budget, deadline)
        if best is None or _better(problem, result, best):
            best = result
    assert best is not None
    stall = 0
    while stall < settings.stall_kicks and not (deadline is not None and deadline()):
        kicked = _kick(problem, best, budget, settings.kick_size, rng)
        trial = _descend(problem, kicked, budget, deadline)
        if _better(problem, trial, best):
            best, stall = trial, 0
        else:
            stall += 1
    return best


# ---------------------------------------------------------------------------------------------
# The start layout: keep what can stay, reattach cut-off parts, dock new modules.


def _start_layout(problem: _Problem) -> IntArray:
    """Current cells for common modules; cut-off parts and new modules placed greedily.

    The main part is the connected group holding the most passive modules (they cannot move),
    then the most modules. Every module outside it is relocated (cut-off modules) or docked (new
    ones), one at a time, to the free border cell of the best (hover margin if the constraint is
    on and unmet, else fitness) partial layout.
    """
    n = problem.n
    common = np.flatnonzero(problem.common)
    anchors = {tuple(problem.anchor[i].tolist()): int(i) for i in common}
    groups = components(anchors) if anchors else []
    placed: dict[int, Cell] = {}
    if groups:

        def rank(group: set) -> tuple[int, int]:
            return (sum(bool(problem.fixed[anchors[c]]) for c in group), len(group))

        main = max(groups, key=rank)
        stray_passive = [
            anchors[c] for g in groups if g is not main for c in g if problem.fixed[anchors[c]]
        ]
        if stray_passive:
            raise ReconfigurationError(
                "passive modules are cut off from the main part of the structure and cannot move; "
                "drop them (remove them from the inventory)"
            )
        placed = {anchors[c]: c for c in main}
    pending = [i for i in range(n) if i not in placed]
    # Heaviest first: they shape the mass centre most.
    pending.sort(key=lambda i: -problem.model.masses[i])
    if not placed:
        first = pending.pop(0)
        placed[first] = (0, 0)
    for i in pending:
        border = list(free_border(placed.values()))
        cells = np.zeros((len(border), n, 2), dtype=np.int64)
        members = np.array(sorted(placed), dtype=np.int64)
        sub_cells = np.array([placed[k] for k in members], dtype=np.int64)
        sub = np.concatenate([members, [i]])
        sub_model = FitnessModel(
            problem.model.masses[sub],
            problem.model.inertias[sub],
            problem.model.max_thrusts[sub],
            problem.model.module_size,
            problem.model.lambda1,
            problem.model.lambda2,
        )
        cells = np.concatenate(
            [np.repeat(sub_cells[None], len(border), axis=0), np.array(border)[:, None, :]], axis=1
        )
        if sub_model.n_actuated >= 3:
            fit = evaluate_cells(cells, sub_model).fitness
            problem.evaluations.add(cells.shape[0])
            margin = (
                hover_margins_cells(cells, sub_model)
                if problem.hover_constraint
                else np.zeros(len(border))
            )
            key = np.where(margin >= 0.0, fit, -1e300 + margin)
            key = np.where(np.isfinite(key), key, -np.inf)
            k = int(np.argmax(key)) if np.any(np.isfinite(key)) else 0
        else:
            k = 0
        placed[i] = (int(border[k][0]), int(border[k][1]))
    return np.array([placed[i] for i in range(n)], dtype=np.int64)


# ---------------------------------------------------------------------------------------------
# Front door.


def _scratch_layout(
    modules: Sequence[Module],
    current: FlightStructure,
    settings: ReconfigureSettings,
    rng: np.random.Generator,
    budget: Budget,
) -> tuple[IntArray, int]:
    """The default optimizer's layout for the new inventory (no knowledge of the current one)
    within ``budget`` and the fitness evaluations it made (as of its last progress report if it
    failed).
    """
    from modquad_opt.errors import InfeasibleHoverError
    from modquad_opt.search.iterated_local_search import (
        LocalSearchSettings,
        run_iterated_local_search,
    )

    model = FitnessModel.from_modules(
        modules, current.module_size, settings.lambda1, settings.lambda2
    )
    search = LocalSearchSettings(hover_constraint=settings.hover_constraint)
    reported = [0]

    def track(progress: Progress) -> None:
        reported[0] = int(progress.evaluations)

    try:
        result = run_iterated_local_search(model, search, rng, budget, track)
    except InfeasibleHoverError as error:
        return error.best_cells, reported[0]
    return result.cells, int(result.evaluations)


class _Stages:
    """The time limit shared out between the stages of a re-plan (all of it with none):
    the from-scratch optimizer until ``SCRATCH`` of the limit, its refinement until ``REFINE``,
    the K scan until ``SCAN``; the docking sequence's exact order and A* stop at the limit (its
    greedy order, which always completes, runs after).
    """

    SCRATCH, REFINE, SCAN = 0.3, 0.4, 0.85

    def __init__(self, timer: BudgetTimer) -> None:
        self.timer = timer
        self.limit = timer.budget.time_limit

    def until(self, share: float) -> Deadline:
        """A deadline at ``share`` of the limit (None without a limit)."""
        if self.limit <= 0:
            return None
        moment = share * self.limit
        return lambda: self.timer.elapsed() >= moment

    def budget(self, share: float) -> Budget:
        """A budget for an optimizer that must end at ``share`` of the limit."""
        if self.limit <= 0:
            return Budget()
        left = max(share * self.limit - self.timer.elapsed(), 1e-6)
        return Budget(left, clock=self.timer.clock)

    def expired(self) -> bool:
        return self.timer.exhausted() is not None


def reconfigure(
    current: FlightStructure,
    modules: Sequence[Module],
    settings: ReconfigureSettings | None = None,
    rng: np.random.Generator | None = None,
    clock: Clock | None = None,
) -> Reconfiguration:
    """Re-plan ``modules`` (the new inventory) from the ``current`` structure.

    Parameters
    ----------
    current : FlightStructure
        The flying layout; its cells are the frame of every returned layout.
    modules : sequence of Module
        The new inventory (validated; ids match the current modules; max_thrust 0 = passive).
    settings : ReconfigureSettings, optional
        Default ``ReconfigureSettings()``.
    rng : numpy Generator
        Drives the from-scratch optimizer and the kicks (default: seeded with 0).
    clock : callable or None
        The clock of ``settings.time_limit`` (s; None = ``time.perf_counter``): every stage
        keeps to its share of the limit (:class:`_Stages`).

    Raises
    ------
    ReconfigurationError
        A new module is passive, a passive module is cut off, no layout within the budget can
        hover (with the hover constraint), or no layout of the front within the move limit has
        a docking order found (the best one that has is the one chosen).
    """
    settings = settings if settings is not None else ReconfigureSettings()
    timer = Budget(settings.time_limit, clock=clock).start()
    stages = _Stages(timer)
    rng = rng if rng is not None else np.random.default_rng(0)
    modules = validate_modules(modules)
    problem, common_ids, new_ids, removed_ids, passive_ids = _build_problem(
        current, modules, settings
    )
    if problem.n <= settings.exact_max_modules:
        points, scratch, stopped_by = _exact_points(problem)
    else:
        points, scratch, stopped_by = _searched_points(
            problem, modules, current, settings, rng, stages
        )
    if not points:
        raise ReconfigurationError(
            f"no connected{' hover-feasible' if problem.hover_constraint else ' over-actuated'} "
            "layout found: add thrust, drop heavy modules or lift the hover constraint"
        )
    front = _pareto_front(points)
    if scratch is None:
        # The reachable reference: the best layout of any number of moves, with the fewest.
        scratch = front[-1]
    limit = settings.max_moves
    within = [p for p in front if limit is None or p.moves <= limit]
    if not within:
        raise ReconfigurationError(
            f"no connected{' hover-feasible' if problem.hover_constraint else ' over-actuated'} "
            f"layout moves at most {limit} modules; the fewest found is {front[0].moves}"
        )
    if not settings.pareto:
        front = within
    # The best layout within the move limit whose docking order is found: the greedy order a
    # passed deadline falls back to can run out of steps on one layout of a large front and
    # still order a point of fewer moves (seen at n = 200 with a 2 s limit).
    failures: list[str] = []
    for chosen in reversed(within):
        try:
            sequence = docking_sequence(
                current.modules,
                current.cells,
                modules,
                chosen.cells,
                current.module_size,
                settings.lambda1,
                settings.lambda2,
                deadline=stages.until(1.0),
            )
            break
        except DockingSequenceError as error:
            failures.append(f"{chosen.moves} moves: {error}")
    else:
        raise ReconfigurationError(
            f"no docking order found for any of the {len(within)} layouts of the front ("
            + "; ".join(failures[:3])
            + ")"
        )
    if stages.expired():
        stopped_by = "time_limit"
    return Reconfiguration(
        modules=modules,
        current=current,
        chosen=chosen,
        front=tuple(front),
        scratch=scratch,
        common_ids=common_ids,
        new_ids=new_ids,
        removed_ids=removed_ids,
        passive_ids=passive_ids,
        sequence=sequence,
        settings=settings,
        wall_time=timer.elapsed(),
        stopped_by=stopped_by,
        evaluations=problem.evaluations.count,
    )


def _exact_points(problem: _Problem) -> tuple[list[FrontPoint], FrontPoint | None, str]:
    """Every layout enumerated (``replan_exact``); the scratch optimum is the best of them."""
    best = exact_front(
        problem.model,
        problem.anchor,
        problem.common,
        problem.fixed,
        problem.hover_constraint,
        problem.evaluations.add,
    )
    points = [
        FrontPoint(k, k, fit, margin, cells) for k, (fit, margin, cells) in sorted(best.items())
    ]
    if not points:
        kind = "hover-feasible" if problem.hover_constraint else "over-actuated"
        raise ReconfigurationError(f"no connected {kind} layout of these modules exists")
    # From scratch with passive modules in place (they cannot move by themselves): the best
    # layout of any number of moves, reached with the fewest (the front's last point).
    return points, None, "complete"


def _searched_points(
    problem: _Problem,
    modules: tuple[Module, ...],
    current: FlightStructure,
    settings: ReconfigureSettings,
    rng: np.random.Generator,
    stages: _Stages,
) -> tuple[list[FrontPoint], FrontPoint | None, str]:
    """The K scan of the local search (module docstring), each stage within its share of the
    time limit; with the limit reached the front holds the K searched so far and the aligned
    from-scratch layout (when it keeps every passive module in place).
    """
    scratch_cells, scratch_evaluations = _scratch_layout(
        modules, current, settings, rng, stages.budget(_Stages.SCRATCH)
    )
    problem.evaluations.add(scratch_evaluations)
    free_problem = _Problem(
        problem.model,
        problem.anchor,
        problem.common,
        np.zeros_like(problem.fixed),
        problem.hover_constraint,
        problem.evaluations,
    )
    scratch_state = _descend(
        free_problem,
        _score(free_problem, scratch_cells),
        problem.n * 4,
        stages.until(_Stages.REFINE),
    )
    scratch_moves, scratch_aligned = free_problem.best_alignment(scratch_state.cells, mirrors=True)
    scratch = FrontPoint(
        scratch_moves, scratch_moves, scratch_state.fitness, scratch_state.margin, scratch_aligned
    )
    scratch_seed = _score(problem, scratch_aligned)
    scratch_valid = not np.any(problem.fixed & np.any(scratch_aligned != problem.anchor, axis=1))

    start = _score(problem, _start_layout(problem))
    k0 = start.moves
    limit = settings.max_moves
    last = max(k0, scratch_moves)
    if limit is not None and not settings.pareto:
        last = max(k0, min(limit, last))
    best_per_k: list[tuple[int, _Scored]] = []
    state = start
    stopped_by = "complete"
    scan = stages.until(_Stages.SCAN)
    for budget in range(k0, last + 1):
        seeds = [state]
        if scratch_valid and scratch_seed.moves <= budget:
            seeds.append(scratch_seed)
        state = _search(problem, seeds, budget, settings, rng, scan)
        best_per_k.append((budget, state))
        if scan is not None and scan():
            stopped_by = "time_limit"
            break
    # Beyond the scratch moves: one more search with the whole budget.
    final_budget = problem.n if limit is None else limit
    if stopped_by == "complete" and final_budget > last:
        seeds = [state] + ([scratch_seed] if scratch_valid else [])
        state = _search(problem, seeds, final_budget, settings, rng, scan)
        best_per_k.append((final_budget, state))
    elif stopped_by == "time_limit" and scratch_valid and scratch_seed.moves > best_per_k[-1][0]:
        # the far end of the front, which the scan did not reach: the from-scratch layout
        within = limit is None or scratch_seed.moves <= limit
        if within:
            best_per_k.append((scratch_seed.moves, scratch_seed))
    points = []
    for k, s in best_per_k:
        if s.margin >= 0.0 or not problem.hover_constraint:
            moves, aligned = problem.best_alignment(s.cells, mirrors=False)
            points.append(FrontPoint(k, moves, s.fitness, s.margin, aligned))
    if np.any(problem.fixed) and points:
        # The free scratch layout moves passive modules, which cannot move by themselves: the
        # reachable reference is the best layout found with passive modules in place.
        return points, None, stopped_by
    return points, scratch, stopped_by


def _pareto_front(points: Sequence[FrontPoint]) -> list[FrontPoint]:
    """Fewest moves first, each point better than the last by more than the relative tolerance
    (the same layout scored in another frame or summation order differs in the last bits), so
    the last point is the best layout reached with the fewest moves.
    """
    front: list[FrontPoint] = []
    for point in sorted(points, key=lambda p: (p.moves, -p.fitness)):
        if not front or point.fitness > front[-1].fitness + _REL_EPS * max(
            1.0, abs(front[-1].fitness)
        ):
            front.append(point)
    return front
