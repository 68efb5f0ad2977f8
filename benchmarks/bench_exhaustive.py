"""Exact exhaustive baseline: wall time by n for heterogeneous, xy-isotropic inventories.

Prints, per n: layouts represented (n! * A001168(n)), layouts evaluated after the exact symmetry
cuts, wall time (median of --repeats runs for n <= 7, one run for n >= 8), evaluation rate and the
optimum. For n <= --uncut-max-n it also times the uncut enumeration (all fixed polyominoes x all n!
assignments, same code) in the same run, so the speed-up is a ratio on the same (shared, noisy)
machine. n = 9 takes minutes: opt in with --max-n 9.

    PYTHONPATH=src/modquad_opt python benchmarks/bench_exhaustive.py            # n = 4..8
    PYTHONPATH=src/modquad_opt python benchmarks/bench_exhaustive.py --max-n 9  # + n = 9
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from modquad_common.module_model import random_inventory
from modquad_opt.model.fitness import FitnessModel
from modquad_opt.search.exhaustive import ExhaustiveSettings, plan_exhaustive, run_exhaustive


def timed(model: FitnessModel, settings: ExhaustiveSettings, repeats: int):
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = run_exhaustive(model, settings)
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--min-n", type=int, default=4)
    parser.add_argument("--max-n", type=int, default=8, help="largest n (9 takes minutes)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per n for n <= 7")
    parser.add_argument(
        "--uncut-max-n", type=int, default=7, help="time the uncut reference up to this n"
    )
    parser.add_argument("--seed", type=int, default=2024)
    args = parser.parse_args()

    print(
        f"# exhaustive baseline, heterogeneous xy-isotropic inventories (masses U(1, 5.5) kg), "
        f"seed {args.seed}; load average at start {os.getloadavg()[0]:.2f} "
        f"on {os.cpu_count()} cores"
    )
    print(
        f"{'n':>2} {'represented':>14} {'evaluated':>12} {'time_s':>9} {'Mlayouts/s':>10} "
        f"{'best_fitness':>14} {'uncut_s':>8} {'speedup':>7}"
    )
    for n in range(args.min_n, args.max_n + 1):
        model = FitnessModel.from_modules(
            random_inventory(n, np.random.default_rng(args.seed + n), 0.4)
        )
        repeats = args.repeats if n <= 7 else 1
        plan = plan_exhaustive(model)
        seconds, result = timed(model, ExhaustiveSettings(), repeats)
        assert result.stopped_by == "complete" and result.evaluations == plan.layouts_evaluated
        uncut = ""
        if n <= args.uncut_max_n:
            uncut_s, reference = timed(model, ExhaustiveSettings(symmetry_cuts=False), repeats)
            assert abs(reference.fitness - result.fitness) <= 1e-12 * abs(result.fitness)
            uncut = f"{uncut_s:8.3f} {uncut_s / seconds:7.1f}"
        print(
            f"{n:>2} {plan.layouts_represented:>14,} {result.evaluations:>12,} {seconds:9.3f} "
            f"{result.evaluations / seconds / 1e6:10.2f} {result.fitness:14.6f} {uncut}",
            flush=True,
        )
    print(f"# load average at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
