"""Docking sequence: the order of single-module steps from the current layout to a target.

A **step** changes one module (issue 11):

* ``drop``: a removed module undocks and leaves; the rest must stay connected;
* ``move``: a module undocks (the rest stays connected) and docks into an empty cell next to at
  least one other module;
* ``dock``: a new module docks into an empty cell next to at least one module.

Passive modules never move (the re-planner keeps their cells); they may be dropped. Every
intermediate structure is therefore connected. Each is scored with the reference vectorised
fitness and the minimum-norm hover margin of the modules it holds (N; ``-inf`` when the actuated
modules are collinear: under-actuated). A step is *hover-feasible* when its margin is >= 0.

Order. Drops, moves and docks are ordered together (a drop may wait: dropping a module early can
leave a layout that cannot hover). A step is *direct* when its module goes straight to its
target cell (or leaves, or docks there); a sequence of direct steps only has the fewest steps
(one per module that differs). With at most :data:`EXACT_MAX_STEPS` steps, a dynamic programme
over the subsets of done steps (the layout after a set of direct steps does not depend on their
order) finds, among all direct orders, the one of best worst-step margin. When no direct order
exists (a module's target is held by a module that can only leave later, e.g. two modules
trading cells), an A* search from the current layout over layouts with any single-module step
finds a shortest sequence (up to :data:`SHORTEST_MAX_LAYOUTS` layouts expanded; parking steps,
one step longer each, are generated only when a layout is taken up again at that cost). With
more steps, or when A* gives up or the deadline passes, a greedy order takes at each step the
direct step of best resulting margin, and when none is possible *parks* a module on a free
border cell that is no target (one extra step); such a sequence is not proven minimal.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import heapq
import itertools
from operator import itemgetter

import numpy as np

from modquad_common.errors import ModquadError
from modquad_common.inventory import Module
from modquad_common.structure import is_collinear
from modquad_opt.model.fitness import (
    evaluate_cells,
    fitness_from_raw_sums,
    FitnessModel,
    hover_margins_cells,
)
from modquad_opt.model.layout_graph import articulation_points, Cell, free_border, neighbours
from modquad_opt.model.moment_sums import margins_from_sums, raw_sums

#: Largest number of steps ordered exactly (2^m subsets are visited).
EXACT_MAX_STEPS = 10
#: Layouts the A* search may expand before it gives up.
SHORTEST_MAX_LAYOUTS = 4_000

#: Parking candidates ranked exactly (after a cheap rank of all of them).
_PARKING_SHORTLIST = 24

#: Is the time up? (a callable polled between units of work; None = never).
Deadline = Callable[[], bool] | None


class DockingSequenceError(ModquadError):
    """No step order keeps the structure connected (the greedy order ran out of steps)."""


@dataclass(frozen=True)
class DockingStep:
    """One step and the structure after it.

    ``from_cell`` / ``to_cell`` are grid cells in the current structure's frame (None for the
    side a dock or drop does not have); ``fitness`` and ``hover_margin`` (N) are those of the
    structure after the step; ``parking`` marks an extra move to a temporary cell.
    """

    kind: str
    module_id: str
    from_cell: Cell | None
    to_cell: Cell | None
    fitness: float
    hover_margin: float
    over_actuated: bool
    parking: bool = False

    @property
    def hover_feasible(self) -> bool:
        return bool(self.over_actuated and self.hover_margin >= 0.0)


@dataclass(frozen=True)
class DockingSequence:
    """Steps from the current layout to the target (``steps[k]`` = step k + 1).

    ``lower_bound`` is the fewest steps any sequence can have (one per module that differs);
    ``minimal`` is True when no sequence has fewer steps (it has ``lower_bound`` steps, or the
    A* search from the current layout found it); ``exact`` when its order was chosen by the
    subset programme (then its worst-step margin is the best of all direct orders of drops,
    moves and docks).
    """

    steps: tuple[DockingStep, ...]
    lower_bound: int
    minimal: bool
    exact: bool
    start_fitness: float
    start_margin: float

    @property
    def worst_margin(self) -> float:
        """Smallest hover margin over the structures after each step (N); +inf if no step."""
        return min((s.hover_margin for s in self.steps), default=float("inf"))

    @property
    def infeasible_steps(self) -> tuple[int, ...]:
        """1-based numbers of the steps whose structure cannot hover (or is under-actuated)."""
        return tuple(k + 1 for k, s in enumerate(self.steps) if not s.hover_feasible)


class _Scorer:
    """Fitness and hover margin of any set of placed modules (cached per layout)."""

    def __init__(
        self, specs: dict[str, Module], module_size: float, lambda1: float, lambda2: float
    ):
        self.specs = specs
        self.module_size = module_size
        self.lambdas = (lambda1, lambda2)
        ids = sorted(specs)
        self.index = {module_id: k for k, module_id in enumerate(ids)}
        self.masses = np.array([specs[i].mass for i in ids], dtype=np.float64)
        self.inertias = np.array([specs[i].inertia for i in ids], dtype=np.float64)
        self.thrusts = np.array([specs[i].max_thrust for i in ids], dtype=np.float64)
        self.cache: dict[frozenset, tuple[float, float, bool]] = {}

    def __call__(self, placed: dict[str, Cell]) -> tuple[float, float, bool]:
        key = frozenset(placed.items())
        if key not in self.cache:
            self.prefetch([placed])
        return self.cache[key]

    def prefetch(self, layouts: Sequence[dict[str, Cell]]) -> None:
        """Score many layouts at once: those holding the same modules in one vectorised call."""
        groups: dict[tuple[str, ...], list[tuple[frozenset, dict[str, Cell]]]] = {}
        for placed in layouts:
            key = frozenset(placed.items())
            if key not in self.cache:
                groups.setdefault(tuple(sorted(placed)), []).append((key, placed))
        for ids, members in groups.items():
            rows = np.array([self.index[i] for i in ids], dtype=np.int64)
            model = FitnessModel(
                self.masses[rows],
                self.inertias[rows],
                self.thrusts[rows],
                self.module_size,
                *self.lambdas,
            )
            pick = itemgetter(*ids)  # C-level look-ups: this runs for every candidate layout
            cells = np.array([pick(placed) for _, placed in members], dtype=np.int64)
            cells = cells.reshape(len(members), len(ids), 2)
            over = np.zeros(len(members), dtype=bool)
            if model.n_actuated >= 3:
                over = ~np.atleast_1d(is_collinear(cells[:, model.actuated]))
            fit = np.full(len(members), -np.inf)
            margin = np.full(len(members), -np.inf)
            if np.any(over):
                fit[over] = evaluate_cells(cells[over], model).fitness
                margin[over] = hover_margins_cells(cells[over], model)
            for (key, _), f, m, o in zip(members, fit, margin, over, strict=True):
                self.cache[key] = (float(f), float(m), bool(o))

    def after_moves(
        self, placed: dict[str, Cell], moves: Sequence[tuple[str, Cell]]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Fitness and hover margin (N) of ``placed`` after each single move (module id ->
        cell), (P,) each, from the raw moment sums of ``placed`` and one delta per move; -inf
        where the actuated modules become collinear.
        """
        if not moves:
            return np.empty(0), np.empty(0)
        ids = sorted(placed)
        rows = np.array([self.index[i] for i in ids], dtype=np.int64)
        model = FitnessModel(
            self.masses[rows],
            self.inertias[rows],
            self.thrusts[rows],
            self.module_size,
            *self.lambdas,
        )
        cells = np.array(itemgetter(*ids)(placed), dtype=np.int64).reshape(len(ids), 2)
        column = {module_id: k for k, module_id in enumerate(ids)}
        which = np.array([column[module_id] for module_id, _ in moves], dtype=np.int64)
        target = np.array([cell for _, cell in moves], dtype=np.int64).reshape(-1, 2)
        count = np.arange(which.size)
        x = np.repeat(cells[None, :, 0].astype(np.float64), which.size, axis=0)
        y = np.repeat(cells[None, :, 1].astype(np.float64), which.size, axis=0)
        x[count, which] = target[:, 0]
        y[count, which] = target[:, 1]
        layouts = np.stack([x, y], axis=2)
        sums = raw_sums(layouts, model.masses, model.actuated)
        fit = fitness_from_raw_sums(sums, model).fitness
        margin = np.where(np.isfinite(fit), margins_from_sums(sums, x, y, model), -np.inf)
        return fit, margin


@dataclass(frozen=True)
class _Task:
    kind: str  # drop | move | dock
    module_id: str
    target: Cell | None


class _Layout:
    """Placed modules (id -> cell) with their occupied cells and articulation points (lazily):
    which module may leave is then a set look-up.
    """

    __slots__ = ("placed", "occupied", "_cut")

    def __init__(self, placed: dict[str, Cell]) -> None:
        self.placed = placed
        self.occupied = set(placed.values())
        self._cut: set[Cell] | None = None

    def can_leave(self, module_id: str) -> bool:
        """The rest stays connected (and is not empty) without this module."""
        if self._cut is None:
            self._cut = articulation_points(self.occupied)
        return len(self.occupied) > 1 and self.placed[module_id] not in self._cut

    def can_dock(self, cell: Cell, leaving: Cell | None = None) -> bool:
        """``cell`` is free and touches a module (other than the one at ``leaving``)."""
        if cell in self.occupied:
            return False
        return any(o in self.occupied and o != leaving for o in neighbours(cell))

    def possible(self, task: _Task) -> bool:
        if task.kind == "drop":
            return self.can_leave(task.module_id)
        assert task.target is not None  # only a drop has no target
        if task.kind == "move":
            here = self.placed[task.module_id]
            return self.can_dock(task.target, here) and self.can_leave(task.module_id)
        return self.can_dock(task.target)

    def after(self, task: _Task, keep_cut: bool = False) -> _Layout:
        """The layout after ``task``; ``keep_cut`` reuses this layout's articulation points (an
        approximation, for ranking candidates only).
        """
        out = _Layout(_apply(task, self.placed))
        if keep_cut:
            self.can_leave(task.module_id)  # computes the cut
            out._cut = self._cut
        return out


def _possible(task: _Task, placed: dict[str, Cell]) -> bool:
    return _Layout(placed).possible(task)


def _apply(task: _Task, placed: dict[str, Cell]) -> dict[str, Cell]:
    out = dict(placed)
    if task.kind == "drop":
        del out[task.module_id]
    else:
        assert task.target is not None  # only a drop has no target
        out[task.module_id] = task.target
    return out


def _step_record(
    task: _Task,
    before: dict[str, Cell],
    after: dict[str, Cell],
    scorer: _Scorer,
    parking: bool = False,
) -> DockingStep:
    fit, margin, over = scorer(after)
    return DockingStep(
        kind=task.kind,
        module_id=task.module_id,
        from_cell=before.get(task.module_id) if task.kind != "dock" else None,
        to_cell=task.target,
        fitness=fit,
        hover_margin=margin,
        over_actuated=over,
        parking=parking,
    )


def _exact_order(
    tasks: list[_Task], placed: dict[str, Cell], scorer: _Scorer, deadline: Deadline = None
) -> list[int] | None:
    """Best worst-margin order of direct steps by a programme over subsets, or None (also when
    the deadline passes).
    """
    m = len(tasks)
    full = (1 << m) - 1
    # best[mask] = (worst margin so far, predecessor mask, task index)
    best: dict[int, tuple[float, int, int]] = {0: (np.inf, -1, -1)}
    layouts = {0: _Layout(placed)}
    frontier = [0]
    for _ in range(m):
        if deadline is not None and deadline():
            return None
        nxt: dict[int, tuple[float, int, int]] = {}
        edges = []
        for mask in frontier:
            here = layouts[mask]
            for k in range(m):
                if mask >> k & 1 or not here.possible(tasks[k]):
                    continue
                new_mask = mask | 1 << k
                if new_mask not in layouts:
                    layouts[new_mask] = here.after(tasks[k])
                edges.append((mask, k, new_mask))
        scorer.prefetch([layouts[new_mask].placed for _, _, new_mask in edges])
        for mask, k, new_mask in edges:
            value = min(best[mask][0], scorer(layouts[new_mask].placed)[1])
            if new_mask not in nxt or value > nxt[new_mask][0]:
                nxt[new_mask] = (value, mask, k)
        best.update(nxt)
        frontier = list(nxt)
        if not frontier:
            return None
    if full not in best:
        return None
    order = []
    mask = full
    while mask:
        _, previous, k = best[mask]
        order.append(k)
        mask = previous
    return order[::-1]


def _greedy(
    tasks: list[_Task],
    placed: dict[str, Cell],
    scorer: _Scorer,
    targets: dict[str, Cell],
    passive: frozenset[str],
) -> tuple[list[DockingStep], dict[str, Cell]]:
    """Direct step of best margin first; park a module when no direct step is possible.

    A parked module may not return before some other step was made (no undoing a parking).
    """
    pending = list(tasks)
    steps: list[DockingStep] = []
    limit = 3 * len(tasks) + 10
    tabu: set[str] = set()
    while pending:
        if len(steps) >= limit:
            raise DockingSequenceError(f"no connected order found within {limit} steps")
        layout = _Layout(placed)
        options = [t for t in pending if t.module_id not in tabu and layout.possible(t)]
        if options:
            task = options[0] if len(options) == 1 else _best_margin(options, placed, scorer)
            after = _apply(task, placed)
            steps.append(_step_record(task, placed, after, scorer))
            pending.remove(task)
            placed = after
            tabu.clear()
            continue
        park = _parking(pending, placed, scorer, targets, passive | tabu)
        if park is None:
            raise DockingSequenceError(
                "no module can leave or reach its target without disconnecting the rest"
            )
        module_id, cell = park
        move = _Task("move", module_id, cell)
        after = _apply(move, placed)
        steps.append(_step_record(move, placed, after, scorer, parking=True))
        if not any(t.module_id == module_id for t in pending):
            pending.append(_Task("move", module_id, targets[module_id]))  # it must come back
        tabu.add(module_id)
        placed = after
    return steps, placed


def _best_margin(options: list[_Task], placed: dict[str, Cell], scorer: _Scorer) -> _Task:
    """The option of best hover margin after it (then fitness, then task order): moves scored
    from moment-sum deltas in one batch, drops and docks (other module sets) one by one.
    """
    moves = [t for t in options if t.kind == "move"]
    fit, margin = scorer.after_moves(
        placed, [(t.module_id, t.target) for t in moves if t.target is not None]
    )
    keys = {id(t): (m, f) for t, f, m in zip(moves, fit, margin, strict=True)}
    for t in options:
        if t.kind != "move":
            f, m, _ = scorer(_apply(t, placed))
            keys[id(t)] = (m, f)
    ranked = [(keys[id(t)], -k) for k, t in enumerate(options)]
    return options[max(range(len(options)), key=lambda k: ranked[k])]


def _parking(pending, placed, scorer, targets, frozen=None):
    """(module id, cell): a module moved to a free border cell that is no target, or None.

    Ranked by: the number of other pending steps it makes possible, then pending modules before
    modules already in place (those must come back), then those sitting on a pending target,
    then the hover margin after it. ``frozen`` modules (passive, just parked; default none) stay.
    All candidates are ranked cheaply first (rechecking only the steps whose target is the
    vacated cell or touches the new one, with this layout's articulation points), then the best
    ``_PARKING_SHORTLIST`` exactly (a shorter list gives far more parking steps).
    """
    frozen = frozenset() if frozen is None else frozen
    blocked = {t.target for t in pending if t.target is not None}
    reserved = set(targets.values())
    pending_ids = {t.module_id for t in pending if t.kind == "move"}
    by_target = {t.target: t for t in pending if t.target is not None}
    by_module = {t.module_id: t for t in pending}
    layout = _Layout(placed)
    border = free_border(layout.occupied)  # free cell -> occupied edge neighbours
    ranked: list[tuple[tuple[int, bool, bool], str, Cell]] = []
    for module_id in sorted(placed):
        if module_id in frozen or module_id not in targets or not layout.can_leave(module_id):
            continue
        here = placed[module_id]
        # the free border of the rest: the layout's, less the cells held only by this module
        near = set(neighbours(here))
        for cell, touching in border.items():
            if cell in reserved or touching - (cell in near) < 1:
                continue
            touched = {by_target.get(c) for c in (here, *neighbours(cell))} | {
                by_module.get(module_id)
            }
            enabled = sum(
                1
                for t in touched
                if t is not None
                and t.module_id != module_id
                and _possible_after(layout, module_id, here, cell, t)
            )
            ranked.append(((enabled, module_id in pending_ids, here in blocked), module_id, cell))
    if not ranked:
        return None
    # The best-ranked few are ranked again exactly (every pending step checked on the layout
    # after the parking, its own articulation points included), then by margin.
    ranked.sort(key=lambda item: item[0], reverse=True)
    shortlist = [(module_id, cell) for _, module_id, cell in ranked[:_PARKING_SHORTLIST]]
    _, margins = scorer.after_moves(placed, shortlist)
    keys = []
    for (module_id, cell), margin in zip(shortlist, margins, strict=True):
        after = layout.after(_Task("move", module_id, cell))
        enabled = sum(1 for t in pending if t.module_id != module_id and after.possible(t))
        keys.append((enabled, module_id in pending_ids, placed[module_id] in blocked, margin))
    return shortlist[max(range(len(keys)), key=lambda k: keys[k])]


def _possible_after(layout: _Layout, moved: str, here: Cell, cell: Cell, task: _Task) -> bool:
    """Is ``task`` possible once ``moved`` went from ``here`` to ``cell``? With ``layout``'s
    articulation points for the modules that leave (an approximation, for ranking).
    """
    if task.kind == "drop":
        return layout.can_leave(task.module_id)
    assert task.target is not None

    def occupied(c: Cell) -> bool:
        return c == cell or (c != here and c in layout.occupied)

    if occupied(task.target):
        return False
    own = cell if task.module_id == moved else layout.placed.get(task.module_id)
    touches = any(occupied(o) and o != own for o in neighbours(task.target))
    if task.kind == "dock":
        return touches
    return touches and (task.module_id == moved or layout.can_leave(task.module_id))


def _shortest(
    placed: dict[str, Cell],
    targets: dict[str, Cell],
    scorer: _Scorer,
    passive: frozenset[str],
    max_expansions: int,
    deadline: Deadline = None,
) -> list[tuple[_Task, bool]] | None:
    """A shortest step sequence from ``placed`` to ``targets`` by A*, or None (more than
    ``max_expansions`` layouts expanded or 50 times as many generated, or the deadline passed).

    h = modules not yet right (each step fixes at most one): admissible and consistent, so the
    first goal taken up has the fewest steps; among equal f the deeper path, then the one of
    better worst margin so far, is expanded first. A direct step keeps f, a parking step (a
    module to a cell that is not its target) raises it by one or two: a layout's parking steps
    are generated only when it is taken up again at f + 1, so layouts that a direct order
    finishes never pay for them.
    """

    def wrong(module_id: str, cell: Cell | None) -> int:
        return int(targets.get(module_id) != cell)

    start = dict(placed)
    h0 = sum(wrong(i, c) for i, c in start.items()) + sum(1 for i in targets if i not in start)
    tie = itertools.count()
    # (f, -g, -(worst margin before this layout), tie, parking pass, g, layout, h, path)
    queue: list = [(h0, 0, -np.inf, next(tie), False, 0, start, h0, [])]
    done_direct: set[frozenset] = set()
    done_parking: set[frozenset] = set()
    expansions = generated = 0
    while queue and expansions < max_expansions and generated < 50 * max_expansions:
        if deadline is not None and expansions % 16 == 0 and deadline():
            return None
        f, _, neg_worst, _, parking_pass, g, state, h, path = heapq.heappop(queue)
        key = frozenset(state.items())
        done = done_parking if parking_pass else done_direct
        if key in done:
            continue
        done.add(key)
        if h == 0:
            return path
        expansions += 1
        # the worst margin of the path including this layout (scored when taken up, so the
        # many parking successors of a layout are not all scored)
        worst = min(-neg_worst, scorer(state)[1]) if path else np.inf
        layout = _Layout(state)
        successors: list[tuple[_Task, bool]] = []
        if not parking_pass:
            for i in state:
                if i not in targets:
                    if layout.can_leave(i):
                        successors.append((_Task("drop", i, None), False))
                elif i not in passive and state[i] != targets[i]:
                    task = _Task("move", i, targets[i])
                    if layout.possible(task):
                        successors.append((task, False))
            for i, cell in targets.items():
                if i not in state and layout.can_dock(cell):
                    successors.append((_Task("dock", i, cell), False))
            # take this layout up again for its parking steps once f + 1 is reached
            heapq.heappush(queue, (f + 1, -g, -worst, next(tie), True, g, state, h, path))
        else:
            for i, cell in state.items():
                if i not in targets or i in passive or not layout.can_leave(i):
                    continue
                rest = layout.occupied - {cell}
                successors += [
                    (_Task("move", i, free), True)
                    for free in free_border(rest)
                    if free != cell and free != targets[i]
                ]
        generated += len(successors)
        for task, parking in successors:
            after = _apply(task, state)
            moved = task.module_id
            h_after = h - wrong(moved, state.get(moved)) + wrong(moved, after.get(moved))
            if frozenset(after.items()) in done_direct:
                continue
            item = (
                g + 1 + h_after,
                -(g + 1),
                -worst,
                next(tie),
                False,
                g + 1,
                after,
                h_after,
                path + [(task, parking)],
            )
            heapq.heappush(queue, item)
    return None


def docking_sequence(
    current_modules: Sequence[Module],
    current_cells: np.ndarray,
    target_modules: Sequence[Module],
    target_cells: np.ndarray,
    module_size: float,
    lambda1: float = 1.0,
    lambda2: float = 1.0,
    deadline: Deadline = None,
) -> DockingSequence:
    """The step order from the current layout to the target (both in the current frame).

    Parameters
    ----------
    current_modules, current_cells : the flying structure, cells (n0, 2).
    target_modules, target_cells : the target layout, cells (n1, 2), same frame; modules matched
        by id. Common modules take the target's spec (e.g. a dead one is passive), removed
        modules keep the current spec until they are dropped.
    module_size : float, m.
    deadline : callable or None
        Polled during the exact programme and A*; once True they give way to the greedy order
        (which always runs to the end, about a second for 200 steps: a sequence is always
        returned).
    """
    specs = {m.id: m for m in current_modules}
    specs.update({m.id: m for m in target_modules})
    scorer = _Scorer(specs, module_size, lambda1, lambda2)
    placed = {
        m.id: (int(c[0]), int(c[1]))
        for m, c in zip(current_modules, np.asarray(current_cells), strict=False)
    }
    targets = {
        m.id: (int(c[0]), int(c[1]))
        for m, c in zip(target_modules, np.asarray(target_cells), strict=False)
    }
    tasks = [_Task("drop", i, None) for i in placed if i not in targets]
    tasks += [_Task("move", i, c) for i, c in targets.items() if i in placed and placed[i] != c]
    tasks += [_Task("dock", i, c) for i, c in targets.items() if i not in placed]
    start_fit, start_margin, _ = scorer(placed)
    lower_bound = len(tasks)
    passive = frozenset(i for i, m in specs.items() if m.passive)
    steps: list[DockingStep] = []
    exact = shortest = False
    order = None
    if len(tasks) <= EXACT_MAX_STEPS:
        order = _exact_order(tasks, placed, scorer, deadline)
    path = None
    if order is not None:
        exact = True
        path = [(tasks[k], False) for k in order]
    elif len(tasks) <= EXACT_MAX_STEPS:
        # Each expansion costs O(n) connectivity work per module: a smaller budget for large
        # structures keeps a failed search short (the greedy order follows).
        budget = SHORTEST_MAX_LAYOUTS if len(placed) <= 12 else SHORTEST_MAX_LAYOUTS // 10
        path = _shortest(placed, targets, scorer, passive, budget, deadline)
        shortest = path is not None
    if path is not None:
        for task, parking in path:
            after = _apply(task, placed)
            steps.append(_step_record(task, placed, after, scorer, parking=parking))
            placed = after
    else:
        try:
            steps, placed = _greedy(tasks, placed, scorer, targets, passive)
        except DockingSequenceError:
            # Last resort: A* with the full budget (no deadline: a sequence must be returned).
            path = _shortest(placed, targets, scorer, passive, SHORTEST_MAX_LAYOUTS)
            if path is None:
                raise
            shortest = True
            for task, parking in path:
                after = _apply(task, placed)
                steps.append(_step_record(task, placed, after, scorer, parking=parking))
                placed = after
    if placed != targets:
        raise DockingSequenceError("the sequence did not reach the target layout")
    return DockingSequence(
        steps=tuple(steps),
        lower_bound=lower_bound,
        minimal=len(steps) == lower_bound or shortest,
        exact=exact,
        start_fitness=start_fit,
        start_margin=start_margin,
    )
