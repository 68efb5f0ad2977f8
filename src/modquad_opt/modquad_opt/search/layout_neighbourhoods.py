"""A layout under local search and its two neighbourhoods, scored as raw moment sums.

* **swap** two modules of different mass between their cells (the cell set, hence every unit
  sum, is unchanged; O(n^2) pairs);
* **move** one module to a free cell on the perimeter, keeping the layout edge-connected: the
  module must be removable (``layout_graph.removable_modules``) and the new cell must touch
  another module.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from modquad_opt.model.fitness import FitnessModel
from modquad_opt.model.layout_graph import removable_modules
from modquad_opt.model.moment_sums import MX, MXX, MXY, MY, MYY, raw_sums, SX, SXX, SXY, SY, SYY

IntArray = npt.NDArray[np.int64]


class LayoutState:
    """Mutable search state: cells of each module, occupancy index and raw sums."""

    def __init__(self, cells: IntArray, model: FitnessModel) -> None:
        self.model = model
        self.set(cells)

    def set(self, cells: IntArray) -> None:
        self.cells = np.array(cells, dtype=np.int64)
        self.sums = raw_sums(self.cells, self.model.masses, self.model.actuated)
        # Occupancy grid with a 2-cell margin: grid[c - origin] is True where a module sits.
        self.origin = self.cells.min(axis=0) - 2
        local = self.cells - self.origin
        self.grid = np.zeros(tuple(local.max(axis=0) + 3), dtype=bool)
        self.grid[local[:, 0], local[:, 1]] = True

    def movable(self) -> np.ndarray:
        """Modules whose removal keeps the layout edge-connected (0-based indices, sorted)."""
        return removable_modules(self.grid, self.cells - self.origin)

    # -- neighbourhoods -----------------------------------------------------------------------

    def swaps(self, pair_i: np.ndarray, pair_j: np.ndarray) -> np.ndarray:
        """Raw sums (P, 10) after swapping the modules of each pair (i, j)."""
        x = self.cells[:, 0].astype(np.float64)
        y = self.cells[:, 1].astype(np.float64)
        dm = self.model.masses[pair_i] - self.model.masses[pair_j]
        xi, yi, xj, yj = x[pair_i], y[pair_i], x[pair_j], y[pair_j]
        sums = np.repeat(self.sums[None], pair_i.shape[0], axis=0)
        # Unit sums change only when one of the two is passive (no D_hat column).
        unit = self.model.actuated.astype(np.float64)
        du = unit[pair_i] - unit[pair_j]
        changes = (xj - xi, yj - yi, xj * xj - xi * xi, yj * yj - yi * yi, xj * yj - xi * yi)
        for column, change in zip((SX, SY, SXX, SYY, SXY), changes, strict=True):
            sums[:, column] += du * change
        # Module i moves to j's cell and vice versa: unit sums unchanged, mass sums shift by dm.
        sums[:, MX] += dm * (xj - xi)
        sums[:, MY] += dm * (yj - yi)
        sums[:, MXX] += dm * (xj * xj - xi * xi)
        sums[:, MYY] += dm * (yj * yj - yi * yi)
        sums[:, MXY] += dm * (xj * yj - xi * yi)
        return sums

    def moves(self):
        """Every connectivity-preserving move of one module to a free perimeter cell.

        Returns (module (P,), target cells (P, 2), raw sums (P, 10), collinear (P,) bool).
        """
        cells = self.cells
        n = cells.shape[0]
        movable = self.movable()
        # Free cells touching the layout, with how many modules they touch.
        g = self.grid
        count_grid = np.zeros(g.shape, dtype=np.int64)
        count_grid[1:-1, 1:-1] = (
            g[2:, 1:-1].astype(np.int64) + g[:-2, 1:-1] + g[1:-1, 2:] + g[1:-1, :-2]
        )
        count_grid[g] = 0
        fx, fy = np.nonzero(count_grid)
        count = count_grid[fx, fy]
        free = np.stack([fx, fy], axis=1) + self.origin
        src = cells[movable]  # (a, 2)
        adjacent = np.abs(src[:, None, :] - free[None, :, :]).sum(axis=2) == 1  # (a, f)
        valid = count[None, :] - adjacent >= 1  # the target must touch a module that stays
        mi, fi = np.nonzero(valid)
        module = movable[mi]
        target = free[fi]
        x0 = cells[module, 0].astype(np.float64)
        y0 = cells[module, 1].astype(np.float64)
        x1 = target[:, 0].astype(np.float64)
        y1 = target[:, 1].astype(np.float64)
        m = self.model.masses[module]
        delta = np.stack(
            [x1 - x0, y1 - y0, x1 * x1 - x0 * x0, y1 * y1 - y0 * y0, x1 * y1 - x0 * y0], axis=1
        )
        unit = self.model.actuated[module].astype(np.float64)[:, None]
        sums = self.sums[None] + np.concatenate([delta * unit, delta * m[:, None]], axis=1)
        # Collinear after the move iff the other n-1 modules share the target's row or column.
        low = cells.min(axis=0) - 1  # targets lie within one cell of the bounding box
        col_x = np.bincount(cells[:, 0] - low[0], minlength=n + 3)[target[:, 0] - low[0]] - (
            x0 == x1
        )
        col_y = np.bincount(cells[:, 1] - low[1], minlength=n + 3)[target[:, 1] - low[1]] - (
            y0 == y1
        )
        collinear = (col_x == n - 1) | (col_y == n - 1)
        return module, target, sums, collinear

    def coords_after_swaps(self, pair_i, pair_j):
        x = np.repeat(self.cells[None, :, 0].astype(np.float64), pair_i.shape[0], axis=0)
        y = np.repeat(self.cells[None, :, 1].astype(np.float64), pair_i.shape[0], axis=0)
        rows = np.arange(pair_i.shape[0])
        x[rows, pair_i], x[rows, pair_j] = x[rows, pair_j], x[rows, pair_i].copy()
        y[rows, pair_i], y[rows, pair_j] = y[rows, pair_j], y[rows, pair_i].copy()
        return x, y

    def coords_after_moves(self, module, target):
        x = np.repeat(self.cells[None, :, 0].astype(np.float64), module.shape[0], axis=0)
        y = np.repeat(self.cells[None, :, 1].astype(np.float64), module.shape[0], axis=0)
        rows = np.arange(module.shape[0])
        x[rows, module] = target[:, 0]
        y[rows, module] = target[:, 1]
        return x, y
