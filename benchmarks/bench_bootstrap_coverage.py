"""Coverage of the bootstrap intervals of Spearman's rho: percentile vs BCa at the study's sizes.

Which interval ``modquad_bringup.evaluation.bootstrap`` prints was decided by this measurement,
before any flight result was looked at: samples of n structures are drawn from a bivariate
normal with Pearson correlation r, whose population Spearman rho is (6 / pi) asin(r / 2); each
replication computes both 95 % intervals from the same resamples; the printed coverage is the
share of replications whose interval holds the population rho (binomial standard error beside
it), and "undefined" the share where the interval could not be formed (BCa at a sample rho of
+-1, or every resample undefined). An undefined interval counts as not covering.

    python benchmarks/bench_bootstrap_coverage.py [--replications 400] [--resamples 1999]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from modquad_bringup.evaluation.bootstrap import METHODS, paired_bootstrap


def population_spearman(r: float) -> float:
    """Spearman's rho of a bivariate normal with Pearson correlation r."""
    return 6.0 / math.pi * math.asin(0.5 * r)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replications", type=int, default=400)
    parser.add_argument("--resamples", type=int, default=1999)
    parser.add_argument("--sizes", type=int, nargs="+", default=[8, 24])
    parser.add_argument("--correlations", type=float, nargs="+", default=[0.0, 0.5, 0.9, 0.97])
    parser.add_argument("--seed", type=int, default=2026)
    args = parser.parse_args()
    start = time.perf_counter()
    print(
        f"95 % intervals, {args.replications} replications, {args.resamples} resamples each, "
        f"seed {args.seed}"
    )
    print("| n | Pearson r | population rho | method | coverage | undefined | median width |")
    print("|---|---|---|---|---|---|---|")
    for n in args.sizes:
        for r in args.correlations:
            truth = population_spearman(r)
            covered = {m: 0 for m in METHODS}
            undefined = {m: 0 for m in METHODS}
            widths: dict[str, list[float]] = {m: [] for m in METHODS}
            rng = np.random.default_rng([args.seed, n, round(1000 * r)])
            for _ in range(args.replications):
                z = rng.standard_normal((n, 2))
                x = z[:, 0]
                y = r * z[:, 0] + math.sqrt(1.0 - r * r) * z[:, 1]
                seed = int(rng.integers(2**63))
                for method in METHODS:
                    interval = paired_bootstrap(
                        x,
                        y,
                        np.random.default_rng(seed),
                        resamples=args.resamples,
                        method=method,
                    )
                    if math.isnan(interval.low):
                        undefined[method] += 1
                        continue
                    widths[method].append(interval.high - interval.low)
                    covered[method] += interval.low <= truth <= interval.high
            for method in METHODS:
                share = covered[method] / args.replications
                error = math.sqrt(share * (1 - share) / args.replications)
                width = float(np.median(widths[method])) if widths[method] else math.nan
                print(
                    f"| {n} | {r:g} | {truth:.3f} | {method} | {100 * share:.1f} % "
                    f"+- {100 * error:.1f} | {100 * undefined[method] / args.replications:.1f} % "
                    f"| {width:.3f} |"
                )
    print(f"wall time {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
