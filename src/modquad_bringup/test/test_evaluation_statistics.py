"""The study's uncertainty (issue 18): bootstrap intervals and permutation p-values of Spearman's
rho against known answers and scipy, the "not resolved" rule, the edge cases of the rank
statistics (issue 20), and the failed-flight classifier on synthetic traces.
"""

import math

import numpy as np
import pytest
from scipy import stats

from modquad_bringup.evaluation.bootstrap import BootstrapError, paired_bootstrap
from modquad_bringup.evaluation.flight_outcome import (
    classify_flight,
    DIVERGED,
    failed,
    FlightOutcomeError,
    NEVER_LIFTED,
    OK,
    TOUCHED_DOWN,
)
from modquad_bringup.evaluation.permutation_test import (
    all_permutations,
    PermutationTestError,
    spearman_permutation_test,
)
from modquad_bringup.evaluation.rank_statistics import (
    paired_neighbour_differences,
    ranks,
    RankStatisticsError,
    resolution,
    spearman,
    spearman_rows,
)

pytestmark = pytest.mark.timeout(120)


def _scipy_statistic(a, b, axis=-1):
    """spearman_rows in scipy.stats.bootstrap's vectorised calling convention."""
    a, b = np.moveaxis(a, axis, -1), np.moveaxis(b, axis, -1)
    shape = a.shape[:-1]
    n = a.shape[-1]
    return spearman_rows(a.reshape(-1, n), b.reshape(-1, n)).reshape(shape)


@pytest.mark.parametrize("method", ["percentile", "BCa"])
@pytest.mark.parametrize("seed", [1, 2])
def test_bootstrap_interval_equals_scipy(method, seed):
    # Same Generator state -> same resamples as scipy.stats.bootstrap(paired=True): the
    # intervals agree to rounding.
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(9)
    y = x + rng.standard_normal(9)
    reference = stats.bootstrap(
        (x, y),
        _scipy_statistic,
        paired=True,
        vectorized=True,
        n_resamples=999,
        method=method,
        rng=np.random.default_rng(5),
        batch=None,
    ).confidence_interval
    mine = paired_bootstrap(x, y, np.random.default_rng(5), resamples=999, method=method)
    assert mine.low == pytest.approx(reference.low, abs=1e-12)
    assert mine.high == pytest.approx(reference.high, abs=1e-12)
    assert mine.estimate == pytest.approx(stats.spearmanr(x, y).statistic, abs=1e-12)
    assert mine.undefined == 0 and mine.resamples == 999


def test_bootstrap_known_answers_and_edges():
    # a perfectly monotone sample: every defined resample has rho = 1, the interval is [1, 1];
    # resamples that drew one value only (rho undefined) are counted, not used
    x = np.arange(4.0)
    interval = paired_bootstrap(x, 2 * x, np.random.default_rng(0), resamples=2000)
    assert (interval.estimate, interval.low, interval.high) == (1.0, 1.0, 1.0)
    # P(all four draws equal) = 4 / 4^4 = 1/64: about 31 of 2000
    assert 10 <= interval.undefined <= 60
    # BCa there: every defined resample ties the estimate (z0 = 0), the same [1, 1]
    bca = paired_bootstrap(x, 2 * x, np.random.default_rng(0), resamples=200, method="BCa")
    assert (bca.low, bca.high) == (1.0, 1.0)
    # a constant metric: rho undefined, so is the interval
    flat = paired_bootstrap(x, np.ones(4), np.random.default_rng(0), resamples=50)
    assert math.isnan(flat.estimate) and math.isnan(flat.low)
    # the interval is reproducible from the seed and brackets the estimate here
    rng = np.random.default_rng(9)
    a, b = rng.standard_normal(12), rng.standard_normal(12)
    one = paired_bootstrap(a, b, np.random.default_rng(3))
    two = paired_bootstrap(a, b, np.random.default_rng(3))
    assert one == two and one.low <= one.estimate <= one.high
    for bad in (
        {"method": "basic"},
        {"level": 1.0},
        {"resamples": 0},
    ):
        with pytest.raises(BootstrapError):
            paired_bootstrap(a, b, np.random.default_rng(0), **bad)
    with pytest.raises(BootstrapError):
        paired_bootstrap(a, b[:5], np.random.default_rng(0))


def test_exact_permutation_p_values_known_answers():
    # n = 4, perfectly ordered: |rho*| = 1 for the identity and its reversal, 2 of 24 pairings
    test = spearman_permutation_test([1, 2, 3, 4], [10, 20, 30, 40], np.random.default_rng(0))
    assert test.exact and test.permutations == 24
    assert test.p_value == pytest.approx(2 / 24) and test.monte_carlo_error == 0.0
    # n = 5, rho = 0.9 (one adjacent swap): |rho*| >= 0.9 for sum d^2 <= 2, i.e. the identity,
    # the 4 adjacent swaps, and their 5 reversals: 10 of 120
    test = spearman_permutation_test([1, 2, 3, 4, 5], [1, 2, 3, 5, 4], np.random.default_rng(0))
    assert test.statistic == pytest.approx(0.9)
    assert test.p_value == pytest.approx(10 / 120)
    # 3! pairings in lexicographic order
    assert all_permutations(3).tolist() == [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exact_permutation_p_value_equals_scipy(seed):
    rng = np.random.default_rng(seed)
    # n = 6: scipy enumerates the pairings of both samples (720^2), larger n is slow there
    x = rng.standard_normal(6)
    y = np.round(x + rng.standard_normal(6), 0)  # ties in y
    reference = stats.permutation_test(
        (x, y),
        _scipy_statistic,
        permutation_type="pairings",
        n_resamples=np.inf,
        vectorized=True,
        alternative="two-sided",
    )
    mine = spearman_permutation_test(x, y, np.random.default_rng(0))
    assert mine.exact and mine.permutations == math.factorial(6)
    assert mine.p_value == pytest.approx(reference.pvalue, abs=1e-12)


def test_monte_carlo_permutation_p_value():
    # n = 12 > 10: seeded Monte Carlo, p within a few standard errors of scipy's (exact
    # enumeration of 12! is out of reach, scipy's own Monte Carlo with many more draws is the
    # reference), error stated, reproducible from the seed
    rng = np.random.default_rng(4)
    x = rng.standard_normal(12)
    y = 0.5 * x + rng.standard_normal(12)
    mine = spearman_permutation_test(x, y, np.random.default_rng(1))
    assert not mine.exact and mine.permutations == 100_000
    assert mine.monte_carlo_error == pytest.approx(
        math.sqrt(mine.p_value * (1 - mine.p_value) / 100_000)
    )
    reference = stats.permutation_test(
        (x, y),
        lambda a, b, axis=-1: _scipy_statistic(a, b, axis),
        permutation_type="pairings",
        n_resamples=200_000,
        vectorized=True,
        rng=np.random.default_rng(2),
    ).pvalue
    assert abs(mine.p_value - reference) < 5 * mine.monte_carlo_error + 1e-3
    assert mine == spearman_permutation_test(x, y, np.random.default_rng(1))
    # a perfect order at n = 12: no random pairing reaches it, p = 1 / (1 + B) > 0
    perfect = spearman_permutation_test(np.arange(12), np.arange(12), np.random.default_rng(0))
    assert perfect.p_value == pytest.approx(1 / 100_001)
    with pytest.raises(PermutationTestError):
        spearman_permutation_test(x, y, np.random.default_rng(0), permutations=0)


def test_rank_statistics_edge_cases():
    # two points are ranked +-1 whatever they are: undefined, nan -- and so is its p-value
    assert math.isnan(spearman([1.0, 2.0], [3.0, 1.0]))
    test = spearman_permutation_test([1.0, 2.0], [3.0, 1.0], np.random.default_rng(0))
    assert math.isnan(test.p_value)
    # one structure has no neighbour: no differences; none at all is refused
    assert paired_neighbour_differences([[1.0, 2.0, 3.0]]) == []
    with pytest.raises(RankStatisticsError):
        paired_neighbour_differences(np.empty((0, 3)))
    # +inf (a failed flight) ranks worst, tied with the other failed one; nan is refused
    assert list(ranks([2.0, math.inf, 1.0, math.inf])) == [2.0, 3.5, 1.0, 3.5]
    with pytest.raises(RankStatisticsError):
        ranks([1.0, math.nan])
    assert spearman([1, 2, 3, 4], [4, 3, math.inf, math.inf]) == pytest.approx(
        stats.spearmanr([1, 2, 3, 4], [4, 3, 9, 9]).statistic
    )


def test_not_resolved_rule():
    # structure medians 1.00, 1.01, 1.02 (spread 0.02) but seeds vary by 0.05: not resolved
    noisy = np.array([[0.98, 1.00, 1.03], [0.99, 1.01, 1.04], [1.00, 1.02, 1.05]])
    r = resolution(noisy)
    assert r.structure_spread == pytest.approx(0.02) and r.noise == pytest.approx(0.05)
    assert not r.resolved
    # the same structures with seed noise 0.005: resolved
    quiet = np.array([[1.0, 1.005], [1.01, 1.012], [1.02, 1.021]])
    assert resolution(quiet).resolved
    # a spread equal to the noise is not above it
    assert not resolution(np.array([[0.0, 1.0], [1.0, 2.0]])).resolved
    # failed rows (inf) are left out of both spreads
    r = resolution(np.array([[1.0, 1.0], [2.0, 2.1], [math.inf, 3.0]]))
    assert r.structure_spread == pytest.approx(1.05) and r.resolved
    with pytest.raises(RankStatisticsError):
        resolution(np.ones(3))


def _trace(z, position_error=None, attitude_error=None):
    times = np.arange(len(z)) * 0.01
    e_p = np.zeros(len(z)) if position_error is None else np.asarray(position_error)
    e_r = np.zeros(len(z)) if attitude_error is None else np.asarray(attitude_error)
    return times, np.asarray(z, dtype=float), e_p, e_r


def test_failed_flight_classifier_on_synthetic_traces():
    climb = np.minimum(np.arange(1000) * 0.01, 1.0)  # 1 m/s climb to 1 m, 10 s at 100 Hz
    assert classify_flight(*_trace(climb), takeoff=5.0) == OK
    # sits on the ground
    assert classify_flight(*_trace(np.zeros(1000)), takeoff=5.0) == NEVER_LIFTED
    # hops 3 cm only (below the 5 cm lift-off height)
    assert classify_flight(*_trace(np.full(1000, 0.03)), takeoff=5.0) == NEVER_LIFTED
    # lifts off only after the take-off window (at 6 s)
    late = np.where(np.arange(1000) < 600, 0.0, 0.5)
    assert classify_flight(*_trace(late), takeoff=5.0) == NEVER_LIFTED
    # climbs, then is back on the ground at 8 s
    down = np.where(np.arange(1000) < 800, climb, 0.0)
    assert classify_flight(*_trace(down), takeoff=5.0) == TOUCHED_DOWN
    # flies away: 1.5 m position error at 7 s
    away = np.where(np.arange(1000) >= 700, 1.5, 0.05)
    assert classify_flight(*_trace(climb, position_error=away), takeoff=5.0) == DIVERGED
    # flips: 2 rad attitude error
    flip = np.where(np.arange(1000) >= 700, 2.0, 0.01)
    assert classify_flight(*_trace(climb, attitude_error=flip), takeoff=5.0) == DIVERGED
    # a large position error in the take-off window (the reference starts 1 m up) is no
    # divergence
    ground_error = np.where(np.arange(1000) < 450, 1.2, 0.0)
    assert classify_flight(*_trace(climb, position_error=ground_error), takeoff=5.0) == OK
    # non-finite state
    blown = climb.copy()
    blown[500] = np.nan
    assert classify_flight(*_trace(blown), takeoff=5.0) == DIVERGED
    assert [failed(o) for o in (OK, NEVER_LIFTED, TOUCHED_DOWN, DIVERGED)] == [
        False,
        True,
        True,
        True,
    ]
    with pytest.raises(FlightOutcomeError):
        failed("crashed")
    with pytest.raises(FlightOutcomeError):
        classify_flight(np.arange(3.0), np.zeros(2), np.zeros(3), np.zeros(3), takeoff=1.0)


def _plus(max_thrust):
    from modquad_common.inventory import Module
    from modquad_common.structure import FlightStructure

    modules = tuple(Module(f"m{k}", 1.0, (0.01, 0.01, 0.02), max_thrust) for k in range(5))
    cells = np.array([[1, 1], [0, 1], [2, 1], [1, 0], [1, 2]])  # centre first
    return FlightStructure(modules, cells, 0.4)


def test_single_loss_hover_margins_of_a_plus_by_hand():
    from modquad_bringup.evaluation.fault_tolerance import (
        flown_modules,
        single_loss_tolerance,
    )
    from modquad_common.geometry import GRAVITY

    tolerance = single_loss_tolerance(_plus(60.0))
    g = GRAVITY
    # intact: five equal 1 kg modules share the weight equally, margin 60 - g
    assert tolerance.intact_margin == pytest.approx(60.0 - g, abs=1e-7)
    # centre dead: the four arms carry 5 g / 4 each
    assert tolerance.margins[0] == pytest.approx(60.0 - 5 * g / 4, abs=1e-7)
    # an arm dead: the opposite arm must carry nothing (its torque has no counterpart), the
    # centre and the two side arms carry 5 g / 3 each
    assert tolerance.margins[1:] == pytest.approx(np.full(4, 60.0 - 5 * g / 3), abs=1e-7)
    assert tolerance.feasible_fraction == 1.0
    assert tolerance.worst_margin == pytest.approx(60.0 - 5 * g / 3, abs=1e-7)
    # max thrusts 15 N: 5 g / 4 = 12.3 N fits, 5 g / 3 = 16.4 N does not
    weak = single_loss_tolerance(_plus(15.0))
    assert weak.feasible_fraction == pytest.approx(1 / 5)
    assert weak.margins[0] == pytest.approx(15.0 - 5 * g / 4, abs=1e-7)
    assert weak.worst_margin < 0
    sample = flown_modules(weak, np.random.default_rng(0), 3)
    assert sample[0] == weak.worst_module and len(set(sample)) == 3


def test_single_loss_of_a_chain_end_is_infeasible():
    from modquad_bringup.evaluation.fault_tolerance import remaining_hover_margin
    from modquad_common.inventory import Module
    from modquad_common.structure import FlightStructure

    # an L of four: losing the corner's neighbour on the short side leaves a collinear rest
    modules = tuple(Module(f"m{k}", 1.0, (0.01, 0.01, 0.02), 60.0) for k in range(4))
    cells = np.array([[0, 0], [1, 0], [2, 0], [0, 1]])
    assert remaining_hover_margin(FlightStructure(modules, cells, 0.4), 3) == -math.inf
