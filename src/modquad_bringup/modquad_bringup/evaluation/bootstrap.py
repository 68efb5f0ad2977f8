"""Bootstrap confidence intervals of a paired statistic (Spearman's rho over structures).

The structures are the sampling unit: a resample draws n (fitness, metric) pairs with
replacement (``rng.integers(0, n, (B, n))``, the draw of scipy's ``stats.bootstrap`` with
``paired=True``, so the same Generator gives the same resamples). Two intervals:

* ``percentile``: the alpha/2 and 1 - alpha/2 quantiles of the resampled statistics (linear
  interpolation, ``np.percentile``'s default, as scipy);
* ``BCa`` (Efron & Tibshirani 1993, 14.3 and eq. 14.15): the quantiles moved by the
  bias-correction z0 = Phi^-1(share of resamples below the estimate, ties counted half) and the
  acceleration a = sum U_i^3 / (6 (sum U_i^2)^1.5), U_i the jackknife influence values.

Which one the study prints is :data:`DEFAULT_METHOD`, chosen by the coverage measurement of
``benchmarks/bench_bootstrap_coverage.py`` (bivariate normal samples with a known population
Spearman rho, n = 8 and 24, the study's sizes), before any flight result was looked at; the
docstring of :data:`DEFAULT_METHOD` gives the figures.

A resample whose statistic is undefined (rho of a resample that drew one structure only, or
only tied values) is left out and counted (:attr:`Interval.undefined`): the interval is then
conditional on a defined resample. BCa is undefined (nan, ``method`` says why) where the
estimate lies strictly beyond every resample (z0 = +-inf) or a jackknife statistic is
undefined; at rho = +-1 every resample ties the estimate (z0 = 0) and the interval is [rho, rho].
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt
from scipy.special import ndtr, ndtri

from .rank_statistics import RankStatisticsError, spearman_rows

FloatArray = npt.NDArray[np.float64]
#: A statistic of paired rows: (R, N), (R, N) -> (R,), nan where undefined.
RowStatistic = Callable[[FloatArray, FloatArray], FloatArray]

METHODS = ("percentile", "BCa")
#: Resamples of every interval of the study.
RESAMPLES = 9999
#: Two-sided confidence level of the intervals.
LEVEL = 0.95
#: The method the study prints.
#:
#: Percentile, chosen by ``benchmarks/bench_bootstrap_coverage.py --replications 300
#: --resamples 999`` (2026-12-24, before the regenerated flights): on bivariate normal
#: structures the two methods' coverage of the population rho was within each other's
#: binomial error (+-1.1 to 1.8 %) everywhere -- n = 8: 96.3/95.7 % (rho 0), 95.7/95.7 %
#: (0.48), 96.0/96.0 % (0.89), 89.0/89.0 % (0.97), percentile/BCa; n = 24: 94.0/95.3,
#: 96.3/95.7, 97.7/96.7, 96.3/96.0 % -- so the simpler interval, which needs no jackknife and
#: is never undefined, is printed. Both under-cover at n = 8 near |rho| = 1.
DEFAULT_METHOD = "percentile"


class BootstrapError(RankStatisticsError):
    """Bootstrap settings out of range (method, level, resamples, sample shapes)."""


@dataclass(frozen=True)
class Interval:
    """A bootstrap confidence interval.

    Attributes
    ----------
    estimate : the statistic on the sample.
    low, high : the interval (nan when undefined).
    level : confidence level, e.g. 0.95.
    method : "percentile" | "BCa" (followed by why, when undefined).
    resamples : B drawn.
    undefined : resamples left out because their statistic was undefined.
    """

    estimate: float
    low: float
    high: float
    level: float
    method: str
    resamples: int
    undefined: int


def paired_bootstrap(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    rng: np.random.Generator,
    statistic: RowStatistic = spearman_rows,
    resamples: int = RESAMPLES,
    level: float = LEVEL,
    method: str = DEFAULT_METHOD,
) -> Interval:
    """The ``level`` bootstrap interval of ``statistic`` over the pairs (x_i, y_i) (N,)."""
    a = np.asarray(x, dtype=np.float64)
    b = np.asarray(y, dtype=np.float64)
    if a.ndim != 1 or a.shape != b.shape:
        raise BootstrapError(f"two samples (N,) of one length expected, got {a.shape}, {b.shape}")
    if method not in METHODS:
        raise BootstrapError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if not 0.0 < level < 1.0:
        raise BootstrapError(f"level must be in (0, 1), got {level}")
    if resamples < 1:
        raise BootstrapError(f"resamples must be >= 1, got {resamples}")
    n = a.size
    estimate = float(statistic(a[None], b[None])[0]) if n else math.nan
    if n == 0 or math.isnan(estimate):
        return Interval(estimate, math.nan, math.nan, level, method, resamples, resamples)
    index = rng.integers(0, n, (resamples, n))
    values = statistic(a[index], b[index])
    defined = values[~np.isnan(values)]
    undefined = resamples - defined.size
    if defined.size == 0:
        return Interval(estimate, math.nan, math.nan, level, method, resamples, undefined)
    alpha = 0.5 * (1.0 - level)
    if method == "percentile":
        low, high = np.percentile(defined, [100.0 * alpha, 100.0 * (1.0 - alpha)])
        return Interval(estimate, float(low), float(high), level, method, resamples, undefined)
    share = (np.count_nonzero(defined < estimate) + np.count_nonzero(defined <= estimate)) / (
        2.0 * defined.size
    )
    if share <= 0.0 or share >= 1.0:
        return Interval(
            estimate,
            math.nan,
            math.nan,
            level,
            "BCa (undefined: the estimate is at the edge of every resample)",
            resamples,
            undefined,
        )
    z0 = float(ndtri(share))
    acceleration = _jackknife_acceleration(a, b, statistic)
    if math.isnan(acceleration):
        return Interval(
            estimate,
            math.nan,
            math.nan,
            level,
            "BCa (undefined: a jackknife statistic is undefined)",
            resamples,
            undefined,
        )
    bounds = []
    for z in (float(ndtri(alpha)), float(ndtri(1.0 - alpha))):
        shifted = z0 + z
        bounds.append(float(ndtr(z0 + shifted / (1.0 - acceleration * shifted))))
    low, high = np.percentile(defined, [100.0 * bounds[0], 100.0 * bounds[1]])
    return Interval(estimate, float(low), float(high), level, method, resamples, undefined)


def _jackknife_acceleration(a: FloatArray, b: FloatArray, statistic: RowStatistic) -> float:
    """A = sum U^3 / (6 (sum U^2)^1.5), U_i = (n - 1)(mean - theta_(i)), leave-one-out theta."""
    n = a.size
    keep = ~np.eye(n, dtype=bool)
    leave_one_out = statistic(
        np.broadcast_to(a, (n, n))[keep].reshape(n, n - 1),
        np.broadcast_to(b, (n, n))[keep].reshape(n, n - 1),
    )
    if np.any(np.isnan(leave_one_out)):
        return math.nan
    influence = (n - 1) * (leave_one_out.mean() - leave_one_out)
    squares = float(np.sum(influence**2))
    if squares == 0.0:
        return 0.0
    return float(np.sum(influence**3)) / (6.0 * squares**1.5)
