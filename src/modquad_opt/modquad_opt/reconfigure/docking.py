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

Order. Drops that are possible at the start come first. A move or dock is *direct* when its
module goes straight to its target cell; a sequence of direct steps only has the fewest steps
(one per module that differs). With at most :data:`EXACT_MAX_STEPS` pending steps, a dynamic
programme over the subsets of done steps (the layout after a set of direct steps does not depend
on their order) finds, among the direct orders, the one of best worst-step margin. When no
direct order exists (a module's target is held by a module that can only leave later, e.g. two
modules trading cells), an A* search over layouts with any single-module step finds a shortest
sequence (up to :data:`SHORTEST_MAX_LAYOUTS` layouts expanded). With more pending steps, or when
A* gives up, a greedy order takes at each step the direct step of best resulting margin, and
when none is possible *parks* a module on a free border cell that is no target (one extra step);
such a sequence is not proven minimal.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from modquad_common.errors import ModquadError
from modquad_common.inventory import Module
from modquad_common.structure import is_collinear
from modquad_opt.model.fitness import evaluate_cells, FitnessModel, hover_margins_cells
from modquad_opt.model.layout_graph import Cell, free_border, is_connected, neighbours

#: Largest number of pending steps ordered exactly (2^m subsets are visited).
EXACT_MAX_STEPS = 10
#: Layouts the A* fallback may expand before it gives up.
SHORTEST_MAX_LAYOUTS = 4_000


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
    A* search found it); ``exact`` when its order was chosen by the subset programme (then its
    worst-step margin is the best of all direct orders that drop removed modules first).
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
        self.cache: dict[frozenset, tuple[float, float, bool]] = {}

    def __call__(self, placed: dict[str, Cell]) -> tuple[float, float, bool]:
        key = frozenset(placed.items())
        if key in self.cache:
            return self.cache[key]
        ids = sorted(placed)
        modules = [self.specs[i] for i in ids]
        model = FitnessModel.from_modules(modules, self.module_size, *self.lambdas)
        cells = np.array([placed[i] for i in ids], dtype=np.int64)
        actuated = cells[model.actuated]
        over = model.n_actuated >= 3 and not is_collinear(actuated)
        if over:
            fit = float(evaluate_cells(cells[None], model).fitness[0])
            margin = float(hover_margins_cells(cells[None], model)[0])
        else:
            fit, margin = -np.inf, -np.inf
        self.cache[key] = (fit, margin, over)
        return self.cache[key]


@dataclass(frozen=True)
class _Task:
    kind: str  # drop | move | dock
    module_id: str
    target: Cell | None


def _possible(task: _Task, placed: dict[str, Cell]) -> bool:
    if task.kind == "drop":
        rest = [c for i, c in placed.items() if i != task.module_id]
        return bool(rest) and is_connected(rest)
    assert task.target is not None  # only a drop has no target
    occupied = {c for i, c in placed.items() if i != task.module_id}
    if task.target in occupied:
        return False
    if task.kind == "move" and not is_connected(occupied):
        return False
    return any(other in occupied for other in neighbours(task.target))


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


def _exact_order(tasks: list[_Task], placed: dict[str, Cell], scorer: _Scorer) -> list[int] | None:
    """Best worst-margin order of direct steps by a programme over subsets, or None."""
    m = len(tasks)
    full = (1 << m) - 1
    # best[mask] = (worst margin so far, predecessor mask, task index)
    best: dict[int, tuple[float, int, int]] = {0: (np.inf, -1, -1)}
    layouts = {0: placed}
    frontier = [0]
    for _ in range(m):
        nxt: dict[int, tuple[float, int, int]] = {}
        for mask in frontier:
            here = layouts[mask]
            worst = best[mask][0]
            for k in range(m):
                if mask >> k & 1 or not _possible(tasks[k], here):
                    continue
                new_mask = mask | 1 << k
                if new_mask not in layouts:
                    layouts[new_mask] = _apply(tasks[k], here)
                value = min(worst, scorer(layouts[new_mask])[1])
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
        options = [t for t in pending if t.module_id not in tabu and _possible(t, placed)]
        if options:
            keys = []
            for k, t in enumerate(options):
                fit, margin, _ = scorer(_apply(t, placed))
                keys.append((margin, fit, -k))
            task = options[max(range(len(options)), key=lambda k: keys[k])]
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


def _parking(pending, placed, scorer, targets, frozen=None):
    """(module id, cell): a module moved to a free border cell that is no target, or None.

    Ranked by: the number of other pending steps it makes possible, then pending modules before
    modules already in place (those must come back), then those sitting on a pending target,
    then the hover margin after it. ``frozen`` modules (passive, just parked; default none) stay.
    """
    frozen = frozenset() if frozen is None else frozen
    blocked = {t.target for t in pending if t.target is not None}
    reserved = set(targets.values())
    pending_ids = {t.module_id for t in pending if t.kind == "move"}
    best = None
    for module_id in sorted(placed):
        if module_id in frozen or module_id not in targets:
            continue
        rest = {c for i, c in placed.items() if i != module_id}
        if not is_connected(rest):
            continue
        for cell in free_border(rest):
            if cell in reserved or cell == placed[module_id]:
                continue
            after = _apply(_Task("move", module_id, cell), placed)
            enabled = sum(1 for t in pending if t.module_id != module_id and _possible(t, after))
            key = (
                enabled,
                module_id in pending_ids,
                placed[module_id] in blocked,
                scorer(after)[1],
            )
            if best is None or key > best[0]:
                best = (key, module_id, cell)
    return None if best is None else (best[1], best[2])


def _shortest(placed, targets, scorer, passive, max_expansions):
    """A* over layouts with any single-module step (h = modules not yet right: admissible, so the
    first goal reached has the fewest steps; among equal f the path of better worst margin so
    far is expanded first). None if more than ``max_expansions`` layouts are expanded.
    """
    import heapq

    def h(state: dict) -> int:
        wrong = sum(1 for i, c in state.items() if targets.get(i) != c)
        return wrong + sum(1 for i in targets if i not in state)

    counter = 0
    start = dict(placed)
    queue: list[tuple[float, float, int, int, dict[str, Cell], list[tuple[_Task, bool]]]] = [
        (h(start), np.inf, counter, 0, start, [])
    ]
    done: set[frozenset] = set()
    while queue and len(done) < max_expansions:
        _, neg_parent, _, g, state, path = heapq.heappop(queue)
        key = frozenset(state.items())
        if key in done:
            continue
        done.add(key)
        worst = min(-neg_parent, scorer(state)[1]) if path else np.inf
        if state == targets:
            return path
        occupied = set(state.values())
        successors = []
        for i, cell in state.items():
            rest = occupied - {cell}
            if not rest or not is_connected(rest):
                continue
            if i not in targets:
                successors.append((_Task("drop", i, None), False))
            elif i not in passive:
                successors += [
                    (_Task("move", i, free), free != targets[i])
                    for free in free_border(rest)
                    if free != cell
                ]
        for i, cell in targets.items():
            if (
                i not in state
                and cell not in occupied
                and any(o in occupied for o in neighbours(cell))
            ):
                successors.append((_Task("dock", i, cell), False))
        for task, parking in successors:
            after = _apply(task, state)
            if frozenset(after.items()) in done:
                continue
            counter += 1
            item = (g + 1 + h(after), -worst, counter, g + 1, after, path + [(task, parking)])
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
) -> DockingSequence:
    """The step order from the current layout to the target (both in the current frame).

    Parameters
    ----------
    current_modules, current_cells : the flying structure, cells (n0, 2).
    target_modules, target_cells : the target layout, cells (n1, 2), same frame; modules matched
        by id. Common modules take the target's spec (e.g. a dead one is passive), removed
        modules keep the current spec until they are dropped.
    module_size : float, m.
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
    steps: list[DockingStep] = []
    # Removed modules go first where they can.
    for task in [t for t in tasks if t.kind == "drop"]:
        if _possible(task, placed):
            after = _apply(task, placed)
            steps.append(_step_record(task, placed, after, scorer))
            placed = after
            tasks.remove(task)
    exact = False
    shortest = False
    order = _exact_order(tasks, placed, scorer) if len(tasks) <= EXACT_MAX_STEPS else None
    if order is not None:
        exact = True
        for k in order:
            after = _apply(tasks[k], placed)
            steps.append(_step_record(tasks[k], placed, after, scorer))
            placed = after
    else:
        passive = frozenset(i for i, m in specs.items() if m.passive)
        path = None
        if len(tasks) <= EXACT_MAX_STEPS:
            # Each expansion costs O(n) connectivity checks per module: a smaller budget for
            # large structures keeps a failed search short (the greedy order follows).
            budget = SHORTEST_MAX_LAYOUTS if len(placed) <= 12 else SHORTEST_MAX_LAYOUTS // 10
            path = _shortest(placed, targets, scorer, passive, budget)
        if path is not None:
            shortest = True
            for task, parking in path:
                after = _apply(task, placed)
                steps.append(_step_record(task, placed, after, scorer, parking=parking))
                placed = after
        else:
            try:
                rest, placed = _greedy(tasks, placed, scorer, targets, passive)
            except DockingSequenceError:
                # Last resort: the full A* budget, whatever the size.
                path = _shortest(placed, targets, scorer, passive, SHORTEST_MAX_LAYOUTS)
                if path is None:
                    raise
                shortest = True
                rest = []
                for task, parking in path:
                    after = _apply(task, placed)
                    rest.append(_step_record(task, placed, after, scorer, parking=parking))
                    placed = after
            steps.extend(rest)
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
