"""Exact re-planning for small inventories: every labelled layout, the best for each move count.

For n <= :data:`EXACT_MAX_MODULES` modules the re-planner (``reconfigure``) enumerates every
fixed polyomino (``polyomino.fixed_polyominoes``, Redelmeier's algorithm) under every assignment
of the n modules (n! each; 3.8 million layouts at n = 7) instead of searching. Moves are counted
as defined in ``reconfigure``: common modules off their current cell under the best translation,
where only translations that keep every passive common module on its cell are allowed. Hover
margins are computed only for layouts that would improve the best of their move count.
"""

from __future__ import annotations

from collections.abc import Callable
import itertools

import numpy as np
import numpy.typing as npt

from modquad_opt.model.fitness import evaluate_cells, FitnessModel, hover_margins_cells
from modquad_opt.model.polyomino import fixed_polyominoes

#: Largest n enumerated exactly (n = 8 would be 2725 x 40320 = 1.1e8 layouts, ~1 min here).
EXACT_MAX_MODULES = 7

IntArray = npt.NDArray[np.int64]


def _fewest_moves(
    cells: IntArray, anchor: IntArray, fixed: npt.NDArray[np.bool_]
) -> tuple[IntArray, IntArray]:
    """Moves (P,) and the translation (P, 2) achieving them for layouts of the common modules.

    A translation t leaves module j in place iff t = anchor_j - cell_j = d_j, so the best one is
    the most frequent d_j, and with passive modules it must be their (common) d; moves = c minus
    the modules it leaves in place, -1 when no translation keeps every passive module (such a
    layout would move a passive module, which cannot move: it is no candidate).
    """
    count = cells.shape[1]
    d = anchor[None] - cells  # (P, c, 2)
    span = 4 * (int(np.abs(d).max()) + 1)
    code = d[..., 0] * span + d[..., 1]  # one integer per difference vector
    same = code[:, :, None] == code[:, None, :]  # (P, c, c)
    stays = same.sum(axis=2)  # modules left in place by translation d_i
    if np.any(fixed):
        f = np.flatnonzero(fixed)
        keeps = np.all(same[:, :, f], axis=2)  # translation d_i keeps every passive module
        stays = np.where(keeps, stays, -1)
    choice = np.argmax(stays, axis=1)
    rows = np.arange(cells.shape[0])
    best = stays[rows, choice]
    moves = np.where(best >= 0, count - best, -1)
    return moves, d[rows, choice]


def exact_front(
    model: FitnessModel,
    anchor: IntArray,
    common: npt.NDArray[np.bool_],
    fixed: npt.NDArray[np.bool_],
    hover_constraint: bool,
    on_evaluated: Callable[[int], None] | None = None,
) -> dict[int, tuple[float, float, IntArray]]:
    """Best layout for each exact move count.

    Parameters
    ----------
    model : FitnessModel of the new inventory (n modules).
    anchor : int array (n, 2), current cell of each common module (current frame).
    common, fixed : bool arrays (n,): module present in the current structure; passive common.
    hover_constraint : bool, keep only layouts with hover margin >= 0.
    on_evaluated : callable, optional, called with the number of layouts scored per shape.

    Returns
    -------
    dict moves -> (fitness, hover margin N, cells (n, 2) in the current frame, translated so
    that it has that many moves at zero translation).
    """
    n = model.n
    perms = np.array(list(itertools.permutations(range(n))), dtype=np.int64)
    common_idx = np.flatnonzero(common)
    best: dict[int, tuple[float, float, IntArray]] = {}
    for shape in fixed_polyominoes(n):
        layouts = shape[perms]  # (P, n, 2): module k sits at shape[perm[k]]
        fit = evaluate_cells(layouts, model).fitness
        if on_evaluated is not None:
            on_evaluated(layouts.shape[0])
        keep = np.isfinite(fit)
        if not np.any(keep):
            continue
        layouts, fit = layouts[keep], fit[keep]
        if common_idx.size:
            moves, shift = _fewest_moves(
                layouts[:, common_idx], anchor[common_idx], fixed[common_idx]
            )
        else:
            moves = np.zeros(fit.shape[0], dtype=np.int64)
            shift = np.zeros((fit.shape[0], 2), dtype=np.int64)
        for k in np.unique(moves):
            if k < 0:
                continue  # moves a passive module
            incumbent = best.get(int(k), (-np.inf,))[0]
            rows = np.flatnonzero((moves == k) & (fit > incumbent))
            if rows.size == 0:
                continue
            rows = rows[np.argsort(-fit[rows], kind="stable")]
            for start in range(0, rows.size, 256):
                chunk = rows[start : start + 256]
                cells = layouts[chunk] + shift[chunk][:, None]
                if hover_constraint:
                    margins = hover_margins_cells(cells, model)
                    ok = np.flatnonzero(margins >= 0.0)
                else:
                    margins = hover_margins_cells(cells[:1], model).repeat(chunk.size)
                    ok = np.arange(chunk.size)
                if ok.size:
                    j = int(ok[0])
                    best[int(k)] = (float(fit[chunk[j]]), float(margins[j]), cells[j].copy())
                    break
    return best
