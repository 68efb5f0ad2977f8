"""The input contract of ``evaluation.rank_statistics``: shapes refused by name, the vectorised
Spearman's nan rows, the clip of a rounding-inflated correlation, frozen records.

Each test names the bug it was written for (issue 20): a shape check removed or weakened
(``or`` made ``and``, a bound moved by one), the nan row count taken from the wrong axis, the
constant-row guard widened or narrowed, the clip's upper end moved, a record made mutable.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from modquad_bringup.evaluation.rank_statistics import (
    paired_neighbour_differences,
    pearson_rows,
    ranks,
    RankStatisticsError,
    resolution,
    spearman,
    spearman_rows,
    Spread,
    spread,
)

pytestmark = pytest.mark.timeout(60)


def test_ranks_refuse_anything_but_one_sample():
    """Catches the (N,) check of ranks removed: a 2-D array would be ranked as one sample."""
    with pytest.raises(RankStatisticsError, match=r"ranks needs one sample \(N,\)"):
        ranks([[1.0, 2.0], [3.0, 4.0]])
    assert ranks([3.0, 1.0, 2.0]).tolist() == [3.0, 1.0, 2.0]


@pytest.mark.parametrize(
    ("a", "b"),
    [
        (np.zeros((2, 4)), np.zeros((2, 5))),  # shapes differ, both (R, N)
        (np.zeros(4), np.zeros(4)),  # one shape, but not (R, N)
    ],
)
def test_spearman_rows_refuses_mismatched_or_flat_arrays(a, b):
    """Catches the shape check of spearman_rows removed or its ``or`` made ``and`` (either
    condition alone must refuse).
    """
    with pytest.raises(RankStatisticsError, match=r"spearman_rows needs two \(R, N\) arrays"):
        spearman_rows(a, b)


@pytest.mark.parametrize(
    ("a", "b"),
    [
        (np.arange(4.0), np.arange(5.0)),  # lengths differ
        (np.zeros((2, 3)), np.zeros((2, 3))),  # one shape, but not (N,)
    ],
)
def test_spearman_refuses_mismatched_or_stacked_samples(a, b):
    """Catches the shape check of spearman removed or its ``or`` made ``and``."""
    with pytest.raises(RankStatisticsError, match="spearman needs two samples of one length"):
        spearman(a, b)


def test_spearman_rows_below_three_values_is_one_nan_per_row():
    """Catches the nan answer sized by the wrong axis: R rows of N = 2 give R nans."""
    rho = spearman_rows(np.arange(8.0).reshape(4, 2), np.ones((4, 2)))
    assert rho.shape == (4,) and np.all(np.isnan(rho))


def test_pearson_rows_constant_row_is_nan_without_a_division():
    """Catches the constant-row guard widened to ``>= 0`` (0 / 0 then runs and warns)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rho = pearson_rows(
            np.array([[2.0, 2.0, 2.0], [1.0, 2.0, 3.0]]), np.array([[1.0, 2.0, 3.0]] * 2)
        )
    assert np.isnan(rho[0]) and rho[1] == 1.0


def test_pearson_rows_small_spreads_are_correlated():
    """Catches the guard moved to ``denominator > 1``: rows whose centred sums of squares are
    small (here 0.02 each) still have a correlation.
    """
    rho = pearson_rows(np.array([[0.0, 0.1, 0.2]]), np.array([[0.0, 0.1, 0.2]]))
    assert rho.tolist() == [1.0]


def test_pearson_rows_clips_a_rounding_excess_to_one():
    """Catches the clip's upper end moved above 1: y = 17/7 x over x = 1..5 rounds to
    numerator / denominator = 1 + 2.2e-16 before the clip (on this machine's einsum).
    """
    x = np.arange(1.0, 6.0)[None]
    rho = pearson_rows(x, x * 17 / 7)
    assert rho.tolist() == [1.0]


def test_spread_of_one_value_and_of_none():
    """Catches the empty-sample check removed or moved to one value."""
    assert spread([4.0]) == Spread(4.0, 4.0, 4.0)
    with pytest.raises(RankStatisticsError, match="spread of an empty sample"):
        spread([])


@pytest.mark.parametrize("shape", [(0, 3), (3, 0), (4,)])
def test_paired_differences_refuse_no_structure_or_no_seed(shape):
    """Catches a bound of the (S >= 1, K >= 1) check dropped or moved (the refusal must be this
    check's, not a later one's).
    """
    with pytest.raises(RankStatisticsError, match=r"metric must be \(S >= 1, K >= 1\)"):
        paired_neighbour_differences(np.zeros(shape))


def test_paired_differences_of_one_seed():
    """Catches the K bound moved to ``<= 1``: one seed per structure is a valid study."""
    assert paired_neighbour_differences([[1.0], [3.0]]) == [Spread(2.0, 2.0, 2.0)]


@pytest.mark.parametrize("shape", [(0, 3), (3, 0), (4,)])
def test_resolution_refuses_no_structure_or_no_seed(shape):
    """Catches a bound of resolution's (S >= 1, K >= 1) check dropped, moved or its ``or``
    made ``and``.
    """
    with pytest.raises(RankStatisticsError, match=r"metric must be \(S >= 1, K >= 1\)"):
        resolution(np.zeros(shape))


def test_resolution_one_structure_one_seed_and_all_failed():
    """Catches the bounds moved to ``<= 1`` (one structure, one seed is a metric with no spread)
    and the all-failed answer changed: every flight failed (+inf) is neither spread nor noise.
    """
    one = resolution([[2.0]])
    assert (one.structure_spread, one.noise, one.resolved) == (0.0, 0.0, False)
    failed = resolution(np.full((3, 2), np.inf))
    assert (failed.structure_spread, failed.noise, failed.resolved) == (0.0, 0.0, False)


def test_records_are_frozen():
    """Catches Spread or Resolution made mutable (they are shared between report tables)."""
    with pytest.raises(dataclasses.FrozenInstanceError):
        spread([1.0]).median = 2.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        resolution([[1.0, 2.0]]).resolved = True  # type: ignore[misc]
