"""Polyominoes: every connected planar layout shape of n grid cells, and its symmetry orbits.

A layout of n docked modules occupies n edge-connected cells of the square grid, i.e. a
polyomino. Shapes equal up to translation are *fixed* polyominoes (OEIS A001168); the exhaustive
baseline enumerates them with Redelmeier's algorithm (D. H. Redelmeier, "Counting polyominoes:
yet another attack", Discrete Math. 36 (1981)), which generates each fixed polyomino exactly once
without a duplicate check, and then keeps one representative per orbit of a symmetry group:

* ``KLEIN`` (order 4): identity, x -> -x, y -> -y and the 180 degree rotation;
* ``DIHEDRAL`` (order 8): ``KLEIN`` plus the 90/270 degree rotations and the two diagonal
  reflections. Its orbits are the free polyominoes (OEIS A000105).

Cells are integer (x, y) grid coordinates (units of the module size l). Every shape returned here
is normalised: minimum x and minimum y are 0 and cells are sorted lexicographically by (x, y).
"""

from __future__ import annotations

from functools import cache
import math

import numpy as np
import numpy.typing as npt

IntArray = npt.NDArray[np.int64]

#: OEIS A001168, fixed polyominoes with n cells, n = 1..20 (used for counts and time estimates).
FIXED_COUNTS = (
    1,
    2,
    6,
    19,
    63,
    216,
    760,
    2725,
    9910,
    36446,
    135268,
    505861,
    1903890,
    7204874,
    27394666,
    104592937,
    400795844,
    1540820542,
    5940738676,
    22964779660,
)
#: OEIS A000105, free polyominoes (orbits of the dihedral group) with n cells, n = 1..20.
FREE_COUNTS = (
    1,
    1,
    2,
    5,
    12,
    35,
    108,
    369,
    1285,
    4655,
    17073,
    63600,
    238591,
    901971,
    3426576,
    13079255,
    50107909,
    192622052,
    742624232,
    2870671950,
)
#: Growth constant of the fixed-polyomino counts (Klarner's constant, ~4.0626), to extrapolate
#: :func:`fixed_count` beyond the table.
GROWTH = 4.0626

#: Linear maps of cell coordinates, as 2x2 integer matrices acting on row vectors (c @ g).
KLEIN = (
    np.array([[1, 0], [0, 1]]),
    np.array([[-1, 0], [0, 1]]),
    np.array([[1, 0], [0, -1]]),
    np.array([[-1, 0], [0, -1]]),
)
DIHEDRAL = KLEIN + (
    np.array([[0, 1], [1, 0]]),
    np.array([[0, 1], [-1, 0]]),
    np.array([[0, -1], [1, 0]]),
    np.array([[0, -1], [-1, 0]]),
)
GROUPS = {4: KLEIN, 8: DIHEDRAL}

#: Largest n enumerated here (n = 12 has 505861 fixed polyominoes, a few seconds in Python).
MAX_CELLS = 12


def fixed_count(n: int) -> int:
    """Number of fixed polyominoes with n cells: A001168 for n <= 20, extrapolated beyond."""
    if n < 1:
        raise ValueError(f"a polyomino has at least one cell, got n = {n}")
    if n <= len(FIXED_COUNTS):
        return FIXED_COUNTS[n - 1]
    return int(FIXED_COUNTS[-1] * GROWTH ** (n - len(FIXED_COUNTS)))


def orbit_count_estimate(n: int, group_order: int) -> int:
    """Number of orbits of n-cell fixed polyominoes under a group of order 4 or 8 (exact for 8 and
    n <= 20; otherwise fixed / order, which is a close lower bound since most shapes are
    asymmetric).
    """
    if group_order == 8 and n <= len(FREE_COUNTS):
        return FREE_COUNTS[n - 1]
    return max(1, math.ceil(fixed_count(n) / group_order))


def _check_n(n: int) -> None:
    if not isinstance(n, (int, np.integer)) or n < 1 or n > MAX_CELLS:
        raise ValueError(f"polyomino size must be an integer in 1..{MAX_CELLS}, got {n!r}")


@cache
def _fixed(n: int) -> IntArray:
    # Redelmeier: grow from the origin, adding only cells of the half plane y > 0 or
    # (y == 0, x >= 0), so that the origin is the lowest-then-leftmost cell of every polyomino.
    # ``untried`` is the list of cells that may still be added in this branch; a cell once put
    # there is never offered again in the branch (``seen``), which makes every polyomino unique.
    found: list[int] = []
    cells: list[tuple[int, int]] = []
    seen = {(0, 0)}

    def grow(untried: list[tuple[int, int]]) -> None:
        untried = list(untried)
        while untried:
            cell = untried.pop()
            cells.append(cell)
            if len(cells) == n:
                for cx, cy in cells:  # flat ints: far faster to turn into an array than tuples
                    found.append(cx)
                    found.append(cy)
            else:
                x, y = cell
                new = [
                    c
                    for c in ((x + 1, y), (x, y + 1), (x - 1, y), (x, y - 1))
                    if (c[1] > 0 or (c[1] == 0 and c[0] >= 0)) and c not in seen
                ]
                seen.update(new)
                grow(untried + new)
                seen.difference_update(new)
            cells.pop()

    grow([(0, 0)])
    shapes = np.array(found, dtype=np.int64).reshape(-1, n, 2)
    result = _normalise(shapes)
    result.setflags(write=False)
    return result


def _normalise(shapes: IntArray) -> IntArray:
    """Translate (P, n, 2) shapes to min x = min y = 0 and sort their cells by (x, y)."""
    shapes = shapes - shapes.min(axis=1, keepdims=True)
    n = shapes.shape[1]
    codes = shapes[..., 0] * n + shapes[..., 1]  # 0 <= x, y < n, so codes are unique per cell
    order = np.argsort(codes, axis=1)
    return np.take_along_axis(shapes, order[..., None], axis=1)


def clear_caches() -> None:
    """Forget the enumerated shapes and orbits (a benchmark timing a cold start calls this)."""
    _fixed.cache_clear()
    _orbits.cache_clear()


def fixed_polyominoes(n: int) -> IntArray:
    """All fixed polyominoes with n cells (1 <= n <= ``MAX_CELLS``), int array (A001168(n), n, 2),
    each normalised (min x = min y = 0, cells sorted by (x, y)). Read-only, cached.
    """
    _check_n(n)
    return _fixed(int(n))


def _codes(shapes: IntArray) -> IntArray:
    """Sorted cell codes x * n + y of normalised shapes: a lexicographically comparable key."""
    n = shapes.shape[1]
    return np.sort(shapes[..., 0] * n + shapes[..., 1], axis=1)


def _transformed_codes(shapes: IntArray, g: npt.ArrayLike) -> IntArray:
    """:func:`_codes` of ``transform(shapes, g)``, without reordering the cells first."""
    moved = shapes @ np.asarray(g)
    moved = moved - moved.min(axis=1, keepdims=True)
    n = shapes.shape[1]
    return np.sort(moved[..., 0] * n + moved[..., 1], axis=1)


def _lex_min(keys: list[IntArray]) -> IntArray:
    """Row-wise lexicographic minimum of equally shaped (P, n) integer key arrays."""
    best = keys[0]
    for key in keys[1:]:
        differ = key != best
        first = np.argmax(differ, axis=1)
        rows = np.arange(key.shape[0])
        smaller = differ.any(axis=1) & (key[rows, first] < best[rows, first])
        best = np.where(smaller[:, None], key, best)
    return best


def transform(shapes: npt.ArrayLike, g: npt.ArrayLike) -> IntArray:
    """Apply the linear map ``g`` (2x2 integer matrix, row-vector convention) to shapes
    (..., n, 2) and normalise them.
    """
    shapes = np.asarray(shapes, dtype=np.int64)
    single = shapes.ndim == 2
    out = _normalise(np.atleast_3d(shapes).reshape(-1, *shapes.shape[-2:]) @ np.asarray(g))
    return out[0] if single else out


@cache
def _orbits(n: int, group_order: int) -> tuple[IntArray, npt.NDArray[np.int64]]:
    shapes = fixed_polyominoes(n)
    canonical = _lex_min([_transformed_codes(shapes, g) for g in GROUPS[group_order]])
    keys, sizes = np.unique(canonical, axis=0, return_counts=True)
    reps = np.stack([keys // n, keys % n], axis=-1).astype(np.int64)
    reps.setflags(write=False)
    sizes = sizes.astype(np.int64)
    sizes.setflags(write=False)
    return reps, sizes


def orbit_representatives(n: int, group_order: int) -> tuple[IntArray, npt.NDArray[np.int64]]:
    """One fixed polyomino per orbit of the symmetry group of order 4 (``KLEIN``) or 8
    (``DIHEDRAL``), and the orbit sizes.

    Returns
    -------
    shapes : int array (S, n, 2)
        The lexicographically smallest normalised member of each orbit (sorted by that key).
    sizes : int array (S,)
        Number of fixed polyominoes in each orbit (divides the group order); they sum to
        A001168(n).
    """
    _check_n(n)
    if group_order not in GROUPS:
        raise ValueError(f"group order must be 4 (Klein) or 8 (dihedral), got {group_order!r}")
    return _orbits(int(n), int(group_order))
