"""Which modules of a layout can move without disconnecting it (articulation points excluded).

A module whose occupied edge neighbours are joined through its 8-neighbourhood ring is removable
(a local test, one table look-up per module, vectorised); only the others get an exact
``scipy.ndimage.label`` check of the grid without them.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy import ndimage

# 8-neighbourhood ring, counter-clockwise from +x: E, NE, N, NW, W, SW, S, SE.
_RING = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))


def _locally_removable_table() -> np.ndarray:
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
    """Modules whose removal keeps the layout edge-connected (0-based indices, sorted).

    Parameters
    ----------
    grid : bool array (X, Y)
        Occupancy of the layout with at least a one-cell free margin; left as it was on return.
    local : int array (n, 2)
        Grid index of each module's cell.
    """
    ring = np.stack([grid[local[:, 0] + dx, local[:, 1] + dy] for dx, dy in _RING], axis=1)
    code = ring.astype(np.int64) @ (1 << np.arange(8))
    candidates = _LOCALLY_REMOVABLE[code]
    for i in np.flatnonzero(~candidates):
        grid[local[i, 0], local[i, 1]] = False
        candidates[i] = ndimage.label(grid)[1] == 1  # default structure: edge connectivity
        grid[local[i, 0], local[i, 1]] = True
    return np.flatnonzero(candidates)
