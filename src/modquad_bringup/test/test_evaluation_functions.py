"""The study's own functions (issue 10) on known answers: the energy split on a hand-computed
hover, Spearman on known rankings, RMS without the take-off on a synthetic trace.
"""

import math

import numpy as np
import pytest
from scipy.stats import spearmanr

from modquad_bringup.evaluation.flight_metrics import (
    energy_split,
    gravity_in_structure_frame,
    hover_energy_per_sample,
    rms,
    saturated_samples,
)
from modquad_bringup.evaluation.rank_statistics import (
    paired_neighbour_differences,
    ranks,
    spearman,
    spread,
)
from modquad_common.geometry import GRAVITY
from modquad_ctrl.allocation import MinNormAllocator
from modquad_ctrl.trajectories import euler_quaternion

SQUARE = np.array([[0.2, 0.2, 0.0], [-0.2, 0.2, 0.0], [-0.2, -0.2, 0.0], [0.2, -0.2, 0.0]])


def test_hover_energy_of_a_level_square_by_hand():
    # Four equal 1 kg modules in a 2x2 square: each carries M g / 4 = g, so the minimum-norm
    # energy per sample is 4 g^2 N^2.
    pinv = MinNormAllocator(SQUARE).pseudo_inverse
    level = np.tile([1.0, 0.0, 0.0, 0.0], (100, 1))
    h = hover_energy_per_sample(pinv, 4.0, level)
    assert h == pytest.approx(np.full(100, 4 * GRAVITY**2), rel=1e-12)
    # flown at exactly the hover thrust for 1 s at 100 Hz: all hover, no rest
    split = energy_split(np.full((100, 4), GRAVITY), h, 100.0)
    assert split.total_sum == pytest.approx(400 * GRAVITY**2, rel=1e-12)
    assert split.hover_sum == pytest.approx(400 * GRAVITY**2, rel=1e-12)
    assert split.rest_sum == pytest.approx(0.0, abs=1e-9)
    assert split.total_integral == pytest.approx(4 * GRAVITY**2, rel=1e-12)  # N^2 s, rate-free
    # 10 % more thrust per module: the rest is (1.21 - 1) of the hover part
    more = energy_split(np.full((100, 4), 1.1 * GRAVITY), h, 100.0)
    assert more.rest_sum == pytest.approx(0.21 * 400 * GRAVITY**2, rel=1e-12)


def test_hover_energy_at_an_attitude_and_off_the_centroid():
    # Tilted square: R^T M g z has the same norm, and with the centroid at the mass centre the
    # minimum-norm force split is equal, so h = |M g|^2 / 4 at any attitude.
    q = euler_quaternion(0.3, -0.2, 1.0)[None]
    assert gravity_in_structure_frame(q)[0] == pytest.approx(
        np.array([math.sin(0.2), math.sin(0.3) * math.cos(0.2), math.cos(0.3) * math.cos(0.2)]),
        abs=1e-12,
    )
    pinv = MinNormAllocator(SQUARE).pseudo_inverse
    assert hover_energy_per_sample(pinv, 4.0, q)[0] == pytest.approx(4 * GRAVITY**2, rel=1e-12)
    # An L (cells (0,0), (1,0), (2,0), (0,1), l = 1 m) with 3 kg on the corner and 1 kg on the
    # others: the mass centre (0.5, 1/6) is off the module centroid (0.75, 0.25), so the
    # minimum-norm vertical forces f = a + b x + c y solve the 3x3 normal equations below.
    cells = np.array([[0, 0], [1, 0], [2, 0], [0, 1]], dtype=float)
    masses = np.array([3.0, 1.0, 1.0, 1.0])
    centre = masses @ cells / masses.sum()
    xy = cells - centre
    positions = np.column_stack([xy, np.zeros(4)])
    basis = np.stack([np.ones(4), xy[:, 0], xy[:, 1]])
    coef = np.linalg.solve(basis @ basis.T, [6 * GRAVITY, 0.0, 0.0])
    vertical = coef @ basis
    level = np.array([[1.0, 0.0, 0.0, 0.0]])
    h = hover_energy_per_sample(MinNormAllocator(positions).pseudo_inverse, 6.0, level)[0]
    assert h == pytest.approx(vertical @ vertical, rel=1e-12)
    assert h > (6 * GRAVITY) ** 2 / 4  # off the centroid costs more than the equal split


def test_spearman_on_known_rankings():
    assert spearman([1, 2, 3, 4, 5], [10, 20, 30, 40, 50]) == pytest.approx(1.0)
    assert spearman([1, 2, 3, 4, 5], [5, 4, 3, 2, 1]) == pytest.approx(-1.0)
    # one swap in five: rho = 1 - 6 sum d^2 / (n (n^2 - 1)) = 1 - 6 * 2 / 120 = 0.9
    assert spearman([1, 2, 3, 4, 5], [1, 2, 3, 5, 4]) == pytest.approx(0.9)
    # ties: ranks are averaged (y ranks 1, 2, 3.5, 5, 3.5)
    assert list(ranks([5, 6, 7, 8, 7])) == [1.0, 2.0, 3.5, 5.0, 3.5]
    x, y = [1, 2, 3, 4, 5], [5, 6, 7, 8, 7]
    assert spearman(x, y) == pytest.approx(spearmanr(x, y).statistic, abs=1e-12)
    assert math.isnan(spearman([1, 2, 3], [4, 4, 4]))


def test_rms_without_take_off_on_a_synthetic_trace():
    times = np.arange(1000) * 0.01  # 10 s at 100 Hz
    errors = np.where(times < 2.0, 1.0, 0.1)  # 1 m during a 2 s take-off, then 0.1 m
    assert rms(errors, times, start=2.0) == pytest.approx(0.1)
    assert rms(errors, times) == pytest.approx(math.sqrt((200 * 1.0 + 800 * 0.01) / 1000))
    vectors = np.column_stack([errors * 0.6, errors * 0.8, np.zeros(1000)])  # norm = errors
    assert rms(vectors, times, start=2.0) == pytest.approx(0.1)


def test_saturation_spread_and_paired_differences():
    thrusts = np.array([[10.0, 60.0], [10.0, 59.0], [60.0, 0.0]])
    assert saturated_samples(thrusts, [60.0, 60.0]) == 2
    s = spread([3.0, 1.0, 2.0, 10.0, 4.0])
    assert (s.median, s.low, s.high) == (3.0, 1.0, 10.0)
    metric = np.array([[1.0, 2.0, 3.0], [2.0, 2.5, 5.0], [0.0, 0.0, 0.0]])
    diffs = paired_neighbour_differences(metric)
    assert [(d.median, d.low, d.high) for d in diffs] == [(1.0, 0.5, 2.0), (-2.5, -5.0, -2.0)]
