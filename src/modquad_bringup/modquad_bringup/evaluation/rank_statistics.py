"""Statistics of the study: ranks, Spearman's rho, medians with spread, paired differences.

Pure numpy / scipy; every function takes plain arrays. The edge cases are part of the contract
(issue 18 / 20), each pinned by a test:

* ranks: 1-based, ties get the mean of the ranks they span (scipy's ``rankdata`` "average");
  +inf is the largest value (a failed flight ranked worst ties with the other failed ones);
  nan is refused (:class:`RankStatisticsError`): a missing value has no rank.
* spearman: Pearson correlation of the tie-averaged ranks (= scipy's ``spearmanr``). Undefined,
  returned as nan, when there are fewer than :data:`MIN_CORRELATION_SIZE` = 3 values (two points
  are ranked +-1 whatever they are: no information) or when either sample is constant.
* paired_neighbour_differences: one structure has no neighbour, so the answer is an empty list;
  no structure at all, or not an (S, K) array, is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.stats import rankdata

from modquad_common.errors import ModquadError

FloatArray = npt.NDArray[np.float64]

#: Fewest values a rank correlation is defined for.
MIN_CORRELATION_SIZE = 3


class RankStatisticsError(ModquadError):
    """Samples a rank statistic cannot take (nan, mismatched shapes, no structure)."""


def _finite_or_inf(values: npt.ArrayLike, name: str) -> FloatArray:
    v = np.asarray(values, dtype=np.float64)
    if np.any(np.isnan(v)):
        raise RankStatisticsError(f"{name} holds nan: a missing value has no rank")
    return v


def ranks(values: npt.ArrayLike) -> FloatArray:
    """1-based ranks of values (N,), ties given the mean of the ranks they span."""
    v = _finite_or_inf(values, "values")
    if v.ndim != 1:
        raise RankStatisticsError(f"ranks needs one sample (N,), got shape {v.shape}")
    return np.asarray(rankdata(v, method="average"), dtype=np.float64)


def spearman_rows(a: npt.ArrayLike, b: npt.ArrayLike) -> FloatArray:
    """Spearman's rho of each row pair of a, b (R, N) -> (R,); nan where a row is constant or
    N < :data:`MIN_CORRELATION_SIZE` (the vectorised form of :func:`spearman`, for the
    bootstrap and permutation tests).
    """
    x = _finite_or_inf(a, "a")
    y = _finite_or_inf(b, "b")
    if x.shape != y.shape or x.ndim != 2:
        raise RankStatisticsError(
            f"spearman_rows needs two (R, N) arrays, got {x.shape}, {y.shape}"
        )
    if x.shape[1] < MIN_CORRELATION_SIZE:
        return np.full(x.shape[0], np.nan)
    rx = rankdata(x, method="average", axis=1)
    ry = rankdata(y, method="average", axis=1)
    return pearson_rows(rx, ry)


def pearson_rows(rx: FloatArray, ry: FloatArray) -> FloatArray:
    """Pearson correlation of each row pair of rx, ry (R, N) -> (R,) (of ranks, for Spearman);
    nan where a row is constant.
    """
    rx = rx - rx.mean(axis=1, keepdims=True)
    ry = ry - ry.mean(axis=1, keepdims=True)
    numerator = np.einsum("ij,ij->i", rx, ry)
    denominator = np.sqrt(np.einsum("ij,ij->i", rx, rx) * np.einsum("ij,ij->i", ry, ry))
    out = np.full(rx.shape[0], np.nan)
    # Centred ranks of a constant row are exactly 0 (its ranks are all equal).
    usable = denominator > 0
    out[usable] = np.clip(numerator[usable] / denominator[usable], -1.0, 1.0)
    return out


def spearman(a: npt.ArrayLike, b: npt.ArrayLike) -> float:
    """Spearman rank correlation of two samples (N,), in [-1, 1]; nan when N < 3 or one sample
    is constant (module docstring).
    """
    x = _finite_or_inf(a, "a")
    y = _finite_or_inf(b, "b")
    if x.shape != y.shape or x.ndim != 1:
        raise RankStatisticsError(
            f"spearman needs two samples of one length, got {x.shape} and {y.shape}"
        )
    return float(spearman_rows(x[None], y[None])[0])


@dataclass(frozen=True)
class Spread:
    """Median and range (min, max) of a sample."""

    median: float
    low: float
    high: float


def spread(values: npt.ArrayLike) -> Spread:
    """Median, min and max of values (K,), K >= 1."""
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        raise RankStatisticsError("spread of an empty sample")
    return Spread(float(np.median(v)), float(np.min(v)), float(np.max(v)))


def paired_neighbour_differences(metric: npt.ArrayLike) -> list[Spread]:
    """Differences of neighbouring structures paired by seed.

    ``metric`` (S, K): structure s (in the order to compare, e.g. by fitness) flown with seed k.
    Returns S - 1 spreads over the K seeds of metric[s + 1, k] - metric[s, k] (an empty list for
    one structure).
    """
    m = np.asarray(metric, dtype=np.float64)
    if m.ndim != 2 or m.shape[0] < 1 or m.shape[1] < 1:
        raise RankStatisticsError(f"metric must be (S >= 1, K >= 1), got {m.shape}")
    return [spread(d) for d in np.diff(m, axis=0)]


@dataclass(frozen=True)
class Resolution:
    """Whether a metric separates the structures at all (issue 18's "not resolved" rule).

    Attributes
    ----------
    structure_spread : max - min over the structures of the per-structure median over seeds.
    noise : the largest seed-to-seed range (max - min over seeds) of any one structure.
    resolved : structure_spread > noise. With one seed per structure there is no measured
        noise (0) and every non-constant metric counts as resolved.
    """

    structure_spread: float
    noise: float
    resolved: bool


def resolution(metric: npt.ArrayLike) -> Resolution:
    """The "not resolved" rule on ``metric`` (S, K), structure s flown with seed k: a metric
    whose spread across structures is not above its seed-to-seed spread gives no rank
    correlation worth printing. +inf (failed flights) counts as neither spread nor noise.
    """
    m = _finite_or_inf(metric, "metric")
    if m.ndim != 2 or m.shape[0] < 1 or m.shape[1] < 1:
        raise RankStatisticsError(f"metric must be (S >= 1, K >= 1), got {m.shape}")
    finite_rows = np.all(np.isfinite(m), axis=1)
    if not np.any(finite_rows):
        return Resolution(0.0, 0.0, False)
    usable = m[finite_rows]
    medians = np.median(usable, axis=1)
    structure_spread = float(medians.max() - medians.min())
    noise = float(np.max(usable.max(axis=1) - usable.min(axis=1)))
    return Resolution(structure_spread, noise, structure_spread > noise)
