"""Compact start layouts of the local search: the n grid cells nearest a centre, heaviest
modules innermost (the fitness rewards a small mass-weighted spread relative to the
unit-weighted one), and randomised variants of them for restarts.

Cells are integer grid coordinates (n, 2); ``cells[i]`` is the cell of module i.
"""

from __future__ import annotations

import heapq

import numpy as np
import numpy.typing as npt

from modquad_common.structure import FACE_STEPS

IntArray = npt.NDArray[np.int64]

# Randomised restarts: noise (cells^2) added to squared distances, and the log-normal spread of
# the aspect ratio; chosen on case1/case2 (benchmarks/bench_default.py) for diverse good basins.
_RESTART_NOISE = 1.5
_RESTART_ASPECT_SIGMA = 0.5


def _square_of_cells(radius: int) -> IntArray:
    """All cells (x, y) with |x|, |y| <= radius, (m, 2): the candidates of a compact layout."""
    grid = np.arange(-radius, radius + 1)
    xs, ys = np.meshgrid(grid, grid, indexing="ij")
    return np.stack([xs.ravel(), ys.ravel()], axis=1)


def grow_edge_connected(pool: IntArray, keys: npt.ArrayLike, n: int) -> IntArray:
    """The n cells of ``pool`` grown edge-connected by smallest key: start at the cell of
    smallest key, then repeatedly add the frontier cell (edge neighbour of the chosen ones) of
    smallest key. When the n cells of smallest key are edge-connected these are exactly they;
    otherwise the nearest connected set. ``pool`` (m, 2) must be edge-connected with m >= n.

    Returns
    -------
    cells : int array (n, 2), in the order they were added.
    """
    keys = np.asarray(keys, dtype=np.float64)
    index = {(int(x), int(y)): k for k, (x, y) in enumerate(pool.tolist())}
    first = int(np.argmin(keys))
    frontier = [(float(keys[first]), first)]
    queued = {first}
    chosen: list[int] = []
    while len(chosen) < n:
        _, k = heapq.heappop(frontier)
        chosen.append(k)
        x, y = pool[k]
        for dx, dy in FACE_STEPS:
            neighbour = index.get((int(x + dx), int(y + dy)))
            if neighbour is not None and neighbour not in queued:
                queued.add(neighbour)
                heapq.heappush(frontier, (float(keys[neighbour]), neighbour))
    return pool[chosen]


def compact_layout(masses: npt.ArrayLike, centre: tuple[float, float] = (0.0, 0.0)) -> IntArray:
    """A compact layout: the n cells nearest to ``centre`` (cells), heaviest modules innermost.

    Ties in distance are broken by angle, so the layout is deterministic and edge-connected
    (a set of cells within a radius of a point, plus a contiguous arc of the next ring).

    Returns
    -------
    cells : int array (n, 2); ``cells[i]`` is the cell of module i.
    """
    masses = np.asarray(masses, dtype=np.float64)
    n = masses.shape[0]
    radius = int(np.ceil(np.sqrt(n))) + 2
    pool = _square_of_cells(radius)
    dx = pool[:, 0] - centre[0]
    dy = pool[:, 1] - centre[1]
    order = np.lexsort((np.arctan2(dy, dx), np.round(dx * dx + dy * dy, 9)))
    chosen = pool[order[:n]]
    cells = np.empty((n, 2), dtype=np.int64)
    cells[np.argsort(-masses, kind="stable")] = chosen
    return cells


def random_compact_layout(masses: npt.ArrayLike, rng: np.random.Generator) -> IntArray:
    """A randomised compact layout (a restart of the search): the n cells of smallest noisy
    elliptic distance to a random centre (aspect ratio exp(N(0, 0.5^2)), random orientation),
    modules assigned by mass to the cells nearest their centroid, with noise. The cells are
    grown edge-connected (:func:`grow_edge_connected`): the n smallest noisy distances alone
    are often not (a diagonal pair at n = 3), and a disconnected start breaks the search (issue
    7: 11 % of n = 3 plans failed).

    Returns
    -------
    cells : int array (n, 2)
    """
    masses = np.asarray(masses, dtype=np.float64)
    n = masses.shape[0]
    radius = int(np.ceil(np.sqrt(n))) + 3
    pool = _square_of_cells(radius)
    centre = rng.random(2)
    aspect = float(np.exp(_RESTART_ASPECT_SIGMA * rng.standard_normal()))
    angle = float(rng.random() * np.pi)
    u = np.cos(angle) * (pool[:, 0] - centre[0]) + np.sin(angle) * (pool[:, 1] - centre[1])
    v = -np.sin(angle) * (pool[:, 0] - centre[0]) + np.cos(angle) * (pool[:, 1] - centre[1])
    base = u * u * aspect + v * v / aspect
    chosen = grow_edge_connected(pool, base + _RESTART_NOISE * rng.random(pool.shape[0]), n)
    spread = ((chosen - chosen.mean(axis=0)) ** 2).sum(axis=1) + _RESTART_NOISE * rng.random(n)
    cells = np.empty((n, 2), dtype=np.int64)
    cells[np.argsort(-masses, kind="stable")] = chosen[np.argsort(spread, kind="stable")]
    return cells
