"""Permutation p-values of Spearman's rho: exact for small n, seeded Monte Carlo above.

Null hypothesis: the metric's order is unrelated to the fitness order, so every pairing of the
metric values with the fitness values is equally likely. Two-sided p-value:
p = P(|rho*| >= |rho|) over the pairings rho* (with a relative tolerance of
:data:`TIE_TOLERANCE`, so a pairing equal to the observed one up to rounding counts).

* n <= :data:`EXACT_UP_TO` (10): all n! pairings are enumerated (10! = 3 628 800); p is exact.
* larger n: B >= :data:`MONTE_CARLO_PERMUTATIONS` (1e5) seeded random pairings,
  p = (1 + #{|rho*| >= |rho|}) / (1 + B) (the observed pairing counted, so p > 0: Phipson &
  Smyth 2010), with its Monte Carlo standard error sqrt(p (1 - p) / B).

Ties (e.g. failed flights ranked worst together) are kept as tie-averaged ranks in every
pairing. Where rho is undefined (n < 3, a constant sample) the p-value is nan.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
import itertools
import math

import numpy as np
import numpy.typing as npt

from .rank_statistics import MIN_CORRELATION_SIZE, ranks, RankStatisticsError, spearman

#: Largest n whose p-value is exact (all n! pairings).
EXACT_UP_TO = 10
#: Random pairings of a Monte Carlo p-value.
MONTE_CARLO_PERMUTATIONS = 100_000
#: |rho*| >= |rho| (1 - TIE_TOLERANCE) counts as at least as extreme.
TIE_TOLERANCE = 1e-12
#: Pairings evaluated per block (memory: block x n floats).
_BLOCK = 1 << 16


class PermutationTestError(RankStatisticsError):
    """Permutation settings out of range (sample shapes, permutation count)."""


@dataclass(frozen=True)
class PermutationTest:
    """A two-sided permutation test of Spearman's rho.

    Attributes
    ----------
    statistic : rho of the sample (nan: undefined).
    p_value : P(|rho*| >= |rho|) (nan when rho is undefined).
    exact : all n! pairings enumerated.
    permutations : pairings evaluated (n! or B).
    monte_carlo_error : standard error of p (0 when exact).
    """

    statistic: float
    p_value: float
    exact: bool
    permutations: int
    monte_carlo_error: float


@functools.lru_cache(maxsize=4)
def all_permutations(n: int) -> npt.NDArray[np.int8]:
    """Every permutation of range(n) (n! rows, int8), lexicographic; cached (10! rows: 36 MB)."""
    if not 0 <= n <= EXACT_UP_TO:
        raise PermutationTestError(f"exact enumeration is for n <= {EXACT_UP_TO}, got {n}")
    flat = np.fromiter(
        itertools.chain.from_iterable(itertools.permutations(range(n))),
        dtype=np.int8,
        count=math.factorial(n) * n,
    )
    out = flat.reshape(math.factorial(n), n)
    out.setflags(write=False)
    return out


def spearman_permutation_test(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    rng: np.random.Generator,
    permutations: int = MONTE_CARLO_PERMUTATIONS,
    exact_up_to: int = EXACT_UP_TO,
) -> PermutationTest:
    """Two-sided permutation test of rho(x, y) for samples (N,) (module docstring); ``rng``
    draws the Monte Carlo pairings (unused when exact).
    """
    a = np.asarray(x, dtype=np.float64)
    b = np.asarray(y, dtype=np.float64)
    if a.ndim != 1 or a.shape != b.shape:
        raise PermutationTestError(
            f"two samples (N,) of one length expected, got {a.shape}, {b.shape}"
        )
    if permutations < 1:
        raise PermutationTestError(f"permutations must be >= 1, got {permutations}")
    if exact_up_to > EXACT_UP_TO:
        raise PermutationTestError(f"exact_up_to must be <= {EXACT_UP_TO}, got {exact_up_to}")
    n = a.size
    rho = spearman(a, b)
    if n < MIN_CORRELATION_SIZE or math.isnan(rho):
        return PermutationTest(rho, math.nan, n <= exact_up_to, 0, 0.0)
    # Centred ranks: a pairing changes only the numerator sum_i rx_i ry_P(i) of rho.
    rx = ranks(a) - 0.5 * (n + 1)
    ry = ranks(b) - 0.5 * (n + 1)
    threshold = abs(rho) * (1.0 - TIE_TOLERANCE) * math.sqrt(float(rx @ rx) * float(ry @ ry))
    if n <= exact_up_to:
        orders = all_permutations(n)
        extreme = 0
        for start in range(0, orders.shape[0], _BLOCK):
            numerators = ry[orders[start : start + _BLOCK]] @ rx
            extreme += int(np.count_nonzero(np.abs(numerators) >= threshold))
        total = orders.shape[0]
        return PermutationTest(rho, extreme / total, True, total, 0.0)
    extreme = 0
    for start in range(0, permutations, _BLOCK):
        rows = min(_BLOCK, permutations - start)
        numerators = rng.permuted(np.broadcast_to(ry, (rows, n)), axis=1) @ rx
        extreme += int(np.count_nonzero(np.abs(numerators) >= threshold))
    p = (1 + extreme) / (1 + permutations)
    return PermutationTest(rho, p, False, permutations, math.sqrt(p * (1.0 - p) / permutations))
