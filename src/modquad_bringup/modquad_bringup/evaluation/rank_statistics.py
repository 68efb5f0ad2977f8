"""Statistics of the study: ranks, Spearman's rho, medians with spread, paired differences.

Pure numpy; every function takes plain arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt


def ranks(values: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """1-based ranks of values (N,), ties given the mean of the ranks they span."""
    v = np.asarray(values, dtype=np.float64)
    order = np.argsort(v, kind="stable")
    sorted_values = v[order]
    out = np.empty(v.size)
    start = 0
    while start < v.size:
        stop = start + 1
        while stop < v.size and sorted_values[stop] == sorted_values[start]:
            stop += 1
        out[order[start:stop]] = 0.5 * (start + stop - 1) + 1.0
        start = stop
    return out


def spearman(a: npt.ArrayLike, b: npt.ArrayLike) -> float:
    """Spearman rank correlation of two samples (N,) (Pearson of the tie-averaged ranks), in
    [-1, 1]; nan when fewer than 3 values or one sample is constant.
    """
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"spearman needs two samples of one length, got {x.shape} and {y.shape}")
    if x.size < 3:
        return float("nan")
    rx, ry = ranks(x) - 0.5 * (x.size + 1), ranks(y) - 0.5 * (y.size + 1)
    denominator = np.sqrt((rx @ rx) * (ry @ ry))
    return float(rx @ ry / denominator) if denominator > 0 else float("nan")


@dataclass(frozen=True)
class Spread:
    """Median and range (min, max) of a sample."""

    median: float
    low: float
    high: float


def spread(values: npt.ArrayLike) -> Spread:
    """Median, min and max of values (K,)."""
    v = np.asarray(values, dtype=np.float64)
    return Spread(float(np.median(v)), float(np.min(v)), float(np.max(v)))


def paired_neighbour_differences(metric: npt.ArrayLike) -> list[Spread]:
    """Differences of neighbouring structures paired by seed.

    ``metric`` (S, K): structure s (in the order to compare, e.g. by fitness) flown with seed k.
    Returns S - 1 spreads over the K seeds of metric[s + 1, k] - metric[s, k].
    """
    m = np.asarray(metric, dtype=np.float64)
    if m.ndim != 2 or m.shape[0] < 2:
        raise ValueError(f"metric must be (S >= 2, K), got {m.shape}")
    return [spread(d) for d in np.diff(m, axis=0)]
