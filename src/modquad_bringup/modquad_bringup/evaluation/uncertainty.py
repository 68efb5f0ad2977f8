"""Rank correlations of fitness with a flight metric, with their uncertainty, from the raw rows
(:mod:`.raw_data`): the "not resolved" rule, failed structures ranked worst, a bootstrap
interval over the structures and a permutation p-value, and the same without the failed ones.

Every metric here is "lower is better" (energy, RMS errors); a structure whose flights failed in
a regime (any noise seed, :mod:`.flight_outcome`) gets +inf, so the failed ones tie for worst.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any
import zlib

import numpy as np
import numpy.typing as npt

from .bootstrap import Interval, paired_bootstrap
from .flight_outcome import OK
from .permutation_test import PermutationTest, spearman_permutation_test
from .rank_statistics import Resolution, resolution

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Correlation:
    """rho(fitness, metric) over some structures in one regime.

    Attributes
    ----------
    structures : how many; failed : how many of them failed (ranked worst, tied).
    resolution : the "not resolved" rule on the structures that did not fail.
    interval, test : bootstrap interval and permutation test, failed ranked worst.
    without_failed : (interval, test) over the structures that did not fail (None: none failed).
    """

    structures: int
    failed: int
    resolution: Resolution
    interval: Interval
    test: PermutationTest
    without_failed: tuple[Interval, PermutationTest] | None

    @property
    def rho(self) -> float:
        return self.interval.estimate


def _seed(key: str) -> int:
    """A fixed seed per table cell (crc32 of its key): reruns draw the same resamples."""
    return zlib.crc32(key.encode())


def regime_matrix(
    flights: Sequence[Mapping[str, Any]], regime: str, labels: Sequence[str], column: str
) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    """(S, K) ``column`` of each structure in ``labels`` x noise seed (seed order) in
    ``regime``, and (S,) whether any flight of the structure failed.
    """
    rows: dict[str, list[Mapping[str, Any]]] = {label: [] for label in labels}
    for row in flights:
        if row["regime"] == regime and row["structure"] in rows:
            rows[row["structure"]].append(row)
    matrix, failed = [], []
    for label in labels:
        mine = sorted(rows[label], key=lambda r: r["noise_seed"])
        if not mine:
            raise ValueError(f"no flight of {label!r} in regime {regime!r}")
        values = [math.inf if r[column] is None else float(r[column]) for r in mine]
        matrix.append(values)
        failed.append(any(r["outcome"] != OK for r in mine))
    return np.array(matrix, dtype=np.float64), np.array(failed)


def correlate(
    fitness: npt.ArrayLike, metric: FloatArray, failed: npt.ArrayLike, key: str
) -> Correlation:
    """Spearman of ``fitness`` (S,) with the per-structure median of ``metric`` (S, K), failed
    structures (``failed`` (S,) bool) ranked worst; ``key`` names the table cell (its seeds).
    """
    f = np.asarray(fitness, dtype=np.float64)
    bad = np.asarray(failed, dtype=bool)
    medians = np.median(metric, axis=1)
    medians[bad] = math.inf
    masked = np.where(bad[:, None], math.inf, metric)
    interval = paired_bootstrap(f, medians, np.random.default_rng(_seed("bootstrap " + key)))
    test = spearman_permutation_test(f, medians, np.random.default_rng(_seed("perm " + key)))
    without = None
    if np.any(bad):
        keep = ~bad
        without = (
            paired_bootstrap(
                f[keep], medians[keep], np.random.default_rng(_seed("bootstrap-ok " + key))
            ),
            spearman_permutation_test(
                f[keep], medians[keep], np.random.default_rng(_seed("perm-ok " + key))
            ),
        )
    return Correlation(f.size, int(np.sum(bad)), resolution(masked), interval, test, without)


def _number(value: float, digits: int = 3) -> str:
    return "nan" if math.isnan(value) else f"{value:.{digits}g}"


def p_value_text(test: PermutationTest) -> str:
    """Text like "p = 0.0004 (exact)" or "p = 1e-05 +- 1e-05 (1e+05 permutations)"."""
    if math.isnan(test.p_value):
        return "p undefined"
    if test.exact:
        return f"p = {test.p_value:.2g} (exact)"
    return (
        f"p = {test.p_value:.2g} +- {test.monte_carlo_error:.1g} "
        f"({test.permutations:.0e} permutations)"
    )


def interval_text(interval: Interval) -> str:
    """Text like "-0.976 [-1, -0.81]"."""
    if math.isnan(interval.estimate):
        return "undefined"
    return f"{_number(interval.estimate)} [{_number(interval.low)}, {_number(interval.high)}]"


def correlation_text(c: Correlation, with_p: bool = True) -> str:
    """A table cell: "not resolved (...)" by the rule, else rho [95 % interval], p."""
    if not c.resolution.resolved:
        return (
            f"not resolved (spread {c.resolution.structure_spread:.2g} <= seed noise "
            f"{c.resolution.noise:.2g})"
        )
    text = interval_text(c.interval)
    if with_p:
        text += f", {p_value_text(c.test)}"
    return text


def without_failed_text(c: Correlation) -> str:
    """The correlation without the failed structures ("—" when none failed)."""
    if c.without_failed is None:
        return "—"
    interval, test = c.without_failed
    return f"{interval_text(interval)}, {p_value_text(test)}"
