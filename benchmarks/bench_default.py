"""Default optimizer (iterated local search) against the paper's GA1 on the shipped inventories.

For each inventory (case1 n=30, case2 n=37) prints, as medians over seeds:

* GA1 (``ga.PRESETS["ga1"]``, PopSize 3000): final fitness and wall time, hover constraint off
  (the paper's GA has no thrust limit);
* the default optimizer's time to reach GA1's median final fitness (``target_fitness``,
  hover constraint off, so the comparison is like for like), and how many seeds reached it within
  ``--target-time-limit``;
* the default optimizer's own final fitness and time with default settings, hover constraint
  on and off;
* a long run (100 stall descents, one seed) as the best reachable reference, and the default's
  time to get within 0.01 % of it.

The machine is shared and noisy: compare the ratios within one run.

Usage::

    PYTHONPATH=src/modquad_opt python benchmarks/bench_default.py [--seeds 3]
        [--ga1-fitness case1=-186.6,case2=-271.5] [--cases case1,case2]
    PYTHONPATH=src/modquad_opt python benchmarks/bench_default.py --small-n   # exactness, n = 4..8
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from modquad_common.inventory import load_inventory
from modquad_opt.model.fitness import FitnessModel, hover_margins_cells
from modquad_opt.search import ga
from modquad_opt.search.iterated_local_search import LocalSearchSettings, run_iterated_local_search
from modquad_opt.search.optimizer import Budget


def timed(fn):
    start = time.perf_counter()
    result = fn()
    return result, time.perf_counter() - start


def parse_targets(text: str | None) -> dict[str, float]:
    if not text:
        return {}
    out = {}
    for item in text.split(","):
        name, value = item.split("=")
        out[name.strip()] = float(value)
    return out


def small_n_exactness(seeds: range) -> None:
    """How often the default settings reach the exact optimum (exhaustive.py) for n = 4..8."""
    from modquad_common.module_model import random_inventory
    from modquad_opt.errors import InfeasibleHoverError
    from modquad_opt.search.exhaustive import ExhaustiveSettings, run_exhaustive

    print("small n: runs that reach the exhaustive optimum (10 random inventories x seeds)")
    print(
        f"{'n':>2} | {'free':>7} | {'thrust 1.15 Mg/n':>16} | "
        f"{'thrust 1.05 Mg/n':>16} | {'s/run':>6}"
    )
    for n in range(4, 9):
        hits = {None: 0, 1.15: 0, 1.05: 0}
        total, spent = 0, 0.0
        for inv in range(10):
            base = FitnessModel.from_modules(
                random_inventory(n, np.random.default_rng(1000 * n + inv), 0.4)
            )
            for factor in hits:
                limits = (
                    base.max_thrusts
                    if factor is None
                    else np.full(n, factor * base.total_mass * 9.81 / n)
                )
                model = FitnessModel(base.masses, base.inertias, limits, base.module_size)
                hover = factor is not None
                exact = run_exhaustive(
                    model, ExhaustiveSettings(hover_constraint=hover), np.random.default_rng(0)
                ).fitness
                for s in seeds:
                    start = time.perf_counter()
                    try:
                        got = run_iterated_local_search(
                            model,
                            LocalSearchSettings(hover_constraint=hover),
                            np.random.default_rng(s),
                        ).fitness
                    except InfeasibleHoverError:
                        got = -np.inf
                    spent += time.perf_counter() - start
                    total += 1
                    hits[factor] += got >= exact - 1e-9 * abs(exact)
        runs = 10 * len(seeds)
        print(
            f"{n:2d} | {hits[None]:3d}/{runs:<3d} | {hits[1.15]:12d}/{runs:<3d} | "
            f"{hits[1.05]:12d}/{runs:<3d} | {spent / total:6.3f}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--seeds", type=int, default=3, help="seeds per configuration (>= 3 for medians)"
    )
    parser.add_argument("--cases", default="case1,case2")
    parser.add_argument(
        "--ga1-fitness", default=None, help="skip GA1 runs: e.g. case1=-186.6,case2=-271.5"
    )
    parser.add_argument(
        "--small-n",
        action="store_true",
        help="only the small-n exactness check against exhaustive.py",
    )
    parser.add_argument(
        "--target-time-limit", type=float, default=30.0, help="s allowed to reach the GA1 fitness"
    )
    args = parser.parse_args()
    given = parse_targets(args.ga1_fitness)
    seeds = range(args.seeds)
    if args.small_n:
        small_n_exactness(seeds)
        return
    rows = []
    for case in args.cases.split(","):
        model = FitnessModel.from_modules(load_inventory(case))
        if case in given:
            ga_fit, ga_time, ga_note = given[case], float("nan"), "given"
        else:
            runs = [
                timed(
                    lambda s=s, model=model: ga.run_ga(
                        model, ga.PRESETS["ga1"], np.random.default_rng(s)
                    )
                )
                for s in seeds
            ]
            ga_fit = float(np.median([r.fitness for r, _ in runs]))
            ga_time = float(np.median([t for _, t in runs]))
            ga_note = (
                "fits "
                + " ".join(f"{r.fitness:.3f}" for r, _ in runs)
                + ", gens "
                + " ".join(str(r.generations) for r, _ in runs)
            )
            print(
                f"{case}: GA1 {ga_note}; times " + " ".join(f"{t:.1f}" for _, t in runs),
                flush=True,
            )

        # Time to reach GA1's median final fitness (constraint off, like the GA).
        reach = LocalSearchSettings(
            hover_constraint=False, target_fitness=ga_fit, max_stall_descents=10**9
        )
        hits = [
            timed(
                lambda s=s, model=model, reach=reach: run_iterated_local_search(
                    model,
                    reach,
                    np.random.default_rng(s),
                    Budget(time_limit=args.target_time_limit),
                )
            )
            for s in seeds
        ]
        reached = [r.stopped_by == "target" for r, _ in hits]
        t_reach = float(
            np.median([t if ok else np.inf for (_, t), ok in zip(hits, reached, strict=True)])
        )
        print(
            f"{case}: time to GA1 fitness "
            + " ".join(f"{t:.3f}({r.stopped_by})" for r, t in hits),
            flush=True,
        )

        # A long run (one seed, 100 stall descents) as a reference for the best reachable fitness,
        # and the default's time to get within 0.01 % of it.
        (long_run, long_time) = timed(
            lambda model=model: run_iterated_local_search(
                model,
                LocalSearchSettings(hover_constraint=False, max_stall_descents=100),
                np.random.default_rng(1000),
            )
        )
        near = long_run.fitness * (1 + 1e-4)
        near_settings = LocalSearchSettings(
            hover_constraint=False, target_fitness=near, max_stall_descents=10**9
        )
        nears = [
            timed(
                lambda s=s, model=model, near_settings=near_settings: run_iterated_local_search(
                    model,
                    near_settings,
                    np.random.default_rng(s),
                    Budget(time_limit=args.target_time_limit),
                )
            )
            for s in seeds
        ]
        near_hit = sum(r.stopped_by == "target" for r, _ in nears)
        t_near = float(np.median([t if r.stopped_by == "target" else np.inf for r, t in nears]))
        print(
            f"{case}: long run {long_run.fitness:.4f} in {long_time:.1f} s; "
            "time to within 0.01 %: " + " ".join(f"{t:.3f}({r.stopped_by})" for r, t in nears),
            flush=True,
        )

        own = {}
        for hover in (False, True):
            runs = [
                timed(
                    lambda s=s, model=model, hover=hover: run_iterated_local_search(
                        model,
                        LocalSearchSettings(hover_constraint=hover),
                        np.random.default_rng(s),
                    )
                )
                for s in seeds
            ]
            margins = [float(hover_margins_cells(r.cells, model)[0]) for r, _ in runs]
            own[hover] = (
                float(np.median([r.fitness for r, _ in runs])),
                float(np.median([t for _, t in runs])),
                min(margins),
            )
            print(
                f"{case}: default hover={hover} fits "
                + " ".join(f"{r.fitness:.4f}" for r, _ in runs)
                + "; times "
                + " ".join(f"{t:.3f}" for _, t in runs)
                + f"; min hover margin {min(margins):.2f} N",
                flush=True,
            )
        rows.append(
            (
                case,
                model.n,
                ga_fit,
                ga_time,
                t_reach,
                sum(reached),
                own,
                long_run.fitness,
                t_near,
                near_hit,
            )
        )

    print()
    print(f"medians over {args.seeds} seeds; wall times on a shared machine (compare ratios)")
    header = (
        f"{'case':6} {'n':>3} | {'GA1 fit':>10} {'GA1 s':>7} | "
        f"{'reach s':>8} {'hit':>4} {'GA1/reach':>9} | "
        f"{'fit (off)':>10} {'s':>6} | {'fit (on)':>10} {'s':>6} {'margin N':>8} | "
        f"{'long fit':>10} {'0.01% s':>8} {'hit':>4}"
    )
    print(header)
    print("-" * len(header))
    for case, n, ga_fit, ga_time, t_reach, hit, own, long_fit, t_near, near_hit in rows:
        ratio = ga_time / t_reach if np.isfinite(t_reach) and t_reach > 0 else float("nan")
        off, on = own[False], own[True]
        print(
            f"{case:6} {n:3d} | {ga_fit:10.4f} {ga_time:7.2f} | "
            f"{t_reach:8.3f} {hit:>2}/{args.seeds} {ratio:9.0f} | "
            f"{off[0]:10.4f} {off[1]:6.3f} | {on[0]:10.4f} {on[1]:6.3f} {on[2]:8.2f} | "
            f"{long_fit:10.4f} {t_near:8.3f} {near_hit:>2}/{args.seeds}"
        )
    print(
        "reach s: time for the default optimizer (hover off) to reach GA1's median final fitness; "
        "0.01% s: to get within 0.01 % of the long run's fitness; "
        "margin N: smallest hover margin, constraint on."
    )


if __name__ == "__main__":
    main()
