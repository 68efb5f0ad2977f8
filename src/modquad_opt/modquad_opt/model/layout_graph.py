"""The edge-adjacency graph of a grid layout: connectivity, articulation points, free border.

Cells are integer (x, y) pairs in units of the module size (see ``structure``); two modules are
docked neighbours when their cells differ by one step along x or y. Plain Python over sets: the
layouts here have at most a few hundred cells and these tests run once per search step.

Which modules can move without disconnecting the layout (:func:`removable_modules`, the local
searches' question every round) has one answer: not an articulation point
(:func:`articulation_points`, Tarjan). A vectorised local test on each module's 8-neighbourhood
ring settles most modules first; Tarjan runs only when some module is not settled by it.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import numpy as np
import numpy.typing as npt

Cell = tuple[int, int]

_STEPS = ((1, 0), (0, 1), (-1, 0), (0, -1))


def neighbours(cell: Cell) -> tuple[Cell, Cell, Cell, Cell]:
    """The four edge neighbours of ``cell`` in face order f1..f4 (+x, +y, -x, -y)."""
    x, y = cell
    return ((x + 1, y), (x, y + 1), (x - 1, y), (x, y - 1))


def as_cells(cells: npt.ArrayLike) -> list[Cell]:
    """An (n, 2) integer array as a list of (x, y) tuples."""
    return [(int(x), int(y)) for x, y in np.asarray(cells, dtype=np.int64).reshape(-1, 2)]


def is_connected(occupied: Iterable[Cell]) -> bool:
    """True when the cells form one edge-connected group (an empty set counts as connected)."""
    cells = set(occupied)
    if not cells:
        return True
    start = next(iter(cells))
    seen = {start}
    stack = [start]
    while stack:
        for other in neighbours(stack.pop()):
            if other in cells and other not in seen:
                seen.add(other)
                stack.append(other)
    return len(seen) == len(cells)


def components(occupied: Iterable[Cell]) -> list[set[Cell]]:
    """The edge-connected groups of the cells, largest first."""
    cells = set(occupied)
    groups = []
    while cells:
        start = cells.pop()
        group = {start}
        stack = [start]
        while stack:
            for other in neighbours(stack.pop()):
                if other in cells:
                    cells.discard(other)
                    group.add(other)
                    stack.append(other)
        groups.append(group)
    return sorted(groups, key=len, reverse=True)


def articulation_points(occupied: Iterable[Cell]) -> set[Cell]:
    """Cells whose removal disconnects the rest (iterative Tarjan low-link, O(n))."""
    cells = set(occupied)
    if len(cells) <= 2:
        return set()
    root = min(cells)
    order = {root: 0}
    low = {root: 0}
    cut: set[Cell] = set()
    root_children = 0
    # Stack of (cell, parent, iterator over neighbours).
    stack: list[tuple[Cell, Cell | None, Iterator[Cell]]] = [(root, None, iter(neighbours(root)))]
    while stack:
        cell, parent, todo = stack[-1]
        advanced = False
        for other in todo:
            if other not in cells or other == parent:
                continue
            if other in order:
                low[cell] = min(low[cell], order[other])
                continue
            order[other] = low[other] = len(order)
            stack.append((other, cell, iter(neighbours(other))))
            advanced = True
            break
        if advanced:
            continue
        stack.pop()
        if parent is None:
            continue
        low[parent] = min(low[parent], low[cell])
        if parent == root:
            root_children += 1
        elif low[cell] >= order[parent]:
            cut.add(parent)
    if root_children > 1:
        cut.add(root)
    return cut


# 8-neighbourhood ring, counter-clockwise from +x: E, NE, N, NW, W, SW, S, SE.
_RING = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))


def _locally_removable_table() -> npt.NDArray[np.bool_]:
    """For each 8-bit ring occupancy code: are the occupied edge neighbours (even bits) one
    group when joined through occupied corners (odd bits)? Then removing the centre cannot
    disconnect the layout. Codes with no edge neighbour cannot occur in a connected layout.
    """
    table = np.zeros(256, dtype=bool)
    for code in range(256):
        bits = [(code >> k) & 1 for k in range(8)]
        edges = [k for k in (0, 2, 4, 6) if bits[k]]
        links = sum(1 for k in (0, 2, 4, 6) if bits[k] and bits[(k + 1) % 8] and bits[(k + 2) % 8])
        groups = len(edges) - links if links < 4 else 1
        table[code] = len(edges) >= 1 and groups <= 1
    return table


_LOCALLY_REMOVABLE = _locally_removable_table()


def removable_modules(
    grid: npt.NDArray[np.bool_], local: npt.NDArray[np.int64]
) -> npt.NDArray[np.int64]:
    """Modules whose removal keeps the layout edge-connected (0-based indices, sorted): the
    modules that are not articulation points.

    Parameters
    ----------
    grid : bool array (X, Y)
        Occupancy of the layout with at least a one-cell free margin (not modified).
    local : int array (n, 2)
        Grid index of each module's cell.
    """
    ring = np.stack([grid[local[:, 0] + dx, local[:, 1] + dy] for dx, dy in _RING], axis=1)
    removable = _LOCALLY_REMOVABLE[ring.astype(np.int64) @ (1 << np.arange(8))]
    if not np.all(removable):
        cells = as_cells(local)
        cut = articulation_points(cells)
        removable = np.array([cell not in cut for cell in cells], dtype=bool)
    return np.flatnonzero(removable)


def free_border(occupied: Iterable[Cell]) -> dict[Cell, int]:
    """Empty cells next to the layout, each with its number of occupied edge neighbours."""
    cells = set(occupied)
    border: dict[Cell, int] = {}
    for cell in cells:
        for other in neighbours(cell):
            if other not in cells:
                border[other] = border.get(other, 0) + 1
    return border
