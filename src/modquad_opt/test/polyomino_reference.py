"""An independent enumerator of fixed polyominoes, the reference of the optimizer tests."""

from __future__ import annotations

import functools

import numpy as np


@functools.cache
def fixed_polyominoes(n: int) -> np.ndarray:
    """Every edge-connected set of n grid cells up to translation, (S, n, 2) int64.

    Grown cell by cell from one cell, each shape translated to min x = min y = 0 and its cells
    sorted, so it is independent of ``modquad_opt.model.polyomino`` (Redelmeier's algorithm).
    """
    shapes = {((0, 0),)}
    for _ in range(n - 1):
        grown = set()
        for shape in shapes:
            occupied = set(shape)
            for x, y in shape:
                for c in ((x + 1, y), (x, y + 1), (x - 1, y), (x, y - 1)):
                    if c not in occupied:
                        cells = occupied | {c}
                        mx = min(p[0] for p in cells)
                        my = min(p[1] for p in cells)
                        grown.add(tuple(sorted((p[0] - mx, p[1] - my) for p in cells)))
        shapes = grown
    return np.array(sorted(shapes), dtype=np.int64)
