"""The exact method (branch-and-bound) against the exhaustive baseline, and its reach beyond it.

Regimes and metrics, fixed before running (issue 17): heterogeneous xy-isotropic inventories
(masses U(1, 5.5) kg, ``random_inventory``), the planner's defaults (hover constraint on,
lambda1 = lambda2 = 1, lambda3 = 0), one thread.

* ``--compare`` (n = 4..9 by default): per n, the inventory of ``bench_exhaustive.py`` (seed
  2024 + n); the exhaustive optimum and the exact one, whether they are identical (relative
  1e-12), and both times.
* ``--scale`` (n = 10, 11, 12 by default): ``--inventories`` inventories per n (seeds
  100 n + k); per run (the shape enumeration included: its cache is cleared) wall and CPU time,
  nodes bounded, layouts scored, the certified gap when it stopped (0 = the proven optimum; a
  run stops after ``--time-limit`` s of the process's CPU time, default 600, so a shared
  machine does not shorten the search; 0 = no limit), the CPU times at which the certified gap
  first fell to 1 % and 0.1 % (from the progress reports; "-" = never), and the gap of the
  default optimizer (default settings, seed 0) to the certified optimum. Prints the medians
  over the inventories.

The load average is printed at the start and the end of every section: the machine is shared.

    python benchmarks/bench_exact.py --compare --max-n 9
    nice -n 10 python benchmarks/bench_exact.py --scale --sizes 10,11,12 --inventories 5
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from modquad_common.module_model import random_inventory  # noqa: E402
from modquad_opt.model import polyomino  # noqa: E402
from modquad_opt.model.fitness import FitnessModel  # noqa: E402
from modquad_opt.planner import certified_gap  # noqa: E402
from modquad_opt.search.branch_and_bound import ExactSettings, run_exact  # noqa: E402
from modquad_opt.search.exhaustive import ExhaustiveSettings, run_exhaustive  # noqa: E402
from modquad_opt.search.iterated_local_search import (  # noqa: E402
    LocalSearchSettings,
    run_iterated_local_search,
)
from modquad_opt.search.optimizer import Budget, Progress  # noqa: E402

MODULE_SIZE = 0.4


def timed(function):
    wall, cpu = time.perf_counter(), time.process_time()
    result = function()
    return result, time.perf_counter() - wall, time.process_time() - cpu


def load() -> str:
    return f"1-min load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"


def compare(min_n: int, max_n: int) -> None:
    print(f"# exact vs exhaustive, hover constraint on; {load()}")
    print(f"{'n':>2} {'exhaustive':>16} {'exact':>16} {'same':>5} {'exh_s':>8} {'exact_s':>8}")
    for n in range(min_n, max_n + 1):
        model = FitnessModel.from_modules(
            random_inventory(n, np.random.default_rng(2024 + n), MODULE_SIZE)
        )
        reference, exhaustive_s, _ = timed(
            lambda model=model: run_exhaustive(model, ExhaustiveSettings(hover_constraint=True))
        )
        exact, exact_s, _ = timed(
            lambda model=model: run_exact(
                model, ExactSettings(hover_constraint=True), np.random.default_rng(0)
            )
        )
        same = abs(exact.fitness - reference.fitness) <= 1e-12 * abs(reference.fitness)
        print(
            f"{n:>2} {reference.fitness:16.10f} {exact.fitness:16.10f} {str(same):>5} "
            f"{exhaustive_s:8.3f} {exact_s:8.3f}",
            flush=True,
        )
    print(f"# end; {load()}")


#: Certified gaps whose first CPU time (s) ``--scale`` prints.
GAP_LEVELS = (0.01, 0.001)


def record_gap(report: Progress, reached: dict[float, float]) -> None:
    """Note the CPU time (``report.elapsed``, s) of the first report at or below each level."""
    if report.upper_bound is None:
        return
    gap = certified_gap(report.best_fitness, report.upper_bound, "time_limit")
    for level in GAP_LEVELS:
        if gap <= level:
            reached.setdefault(level, report.elapsed)


def scale(sizes: list[int], inventories: int, time_limit: float) -> None:
    print(
        f"# exact method at scale, hover constraint on, time limit {time_limit:g} s, "
        f"{inventories} inventories per n; {load()}"
    )
    print(
        f"{'n':>2} {'seed':>5} {'optimum/best':>14} {'stopped':>10} {'gap':>9} {'wall_s':>8} "
        f"{'cpu_s':>8} {'nodes':>9} {'scored':>9} {'default':>14} {'default_gap':>11} "
        f"{'cpu@1%':>8} {'cpu@0.1%':>8}"
    )
    for n in sizes:
        rows = []
        for k in range(inventories):
            seed = 100 * n + k
            model = FitnessModel.from_modules(
                random_inventory(n, np.random.default_rng(seed), MODULE_SIZE)
            )
            polyomino.clear_caches()  # every run pays the shape enumeration, as a plan does
            reached: dict[float, float] = {}
            result, wall, cpu = timed(
                lambda model=model, reached=reached: run_exact(
                    model,
                    ExactSettings(hover_constraint=True),
                    np.random.default_rng(0),
                    Budget(time_limit=time_limit, clock=time.process_time),
                    lambda report, reached=reached: record_gap(report, reached),
                )
            )
            gap = certified_gap(result.fitness, result.upper_bound, result.stopped_by)
            for level in GAP_LEVELS:
                if gap <= level:
                    reached.setdefault(level, cpu)
            default = run_iterated_local_search(
                model, LocalSearchSettings(hover_constraint=True), np.random.default_rng(0)
            )
            # against the certified optimum (or, after a time limit, its bound: a gap bound)
            default_gap = (result.upper_bound - default.fitness) / abs(result.upper_bound)
            default_gap = max(default_gap, 0.0)  # equal layouts differ in the last bits only
            rows.append((wall, cpu, result.generations, gap, default_gap))
            at_levels = " ".join(
                f"{reached[level]:8.1f}" if level in reached else f"{'-':>8}"
                for level in GAP_LEVELS
            )
            print(
                f"{n:>2} {seed:>5} {result.fitness:14.6f} {result.stopped_by!s:>10} "
                f"{100 * gap:8.4f}% {wall:8.2f} {cpu:8.2f} {result.generations:>9} "
                f"{result.evaluations:>9} {default.fitness:14.6f} {100 * default_gap:10.4f}% "
                f"{at_levels}",
                flush=True,
            )
        walls, cpus, nodes, gaps, default_gaps = zip(*rows, strict=True)
        print(
            f"{n:>2} median: wall {statistics.median(walls):.2f} s, CPU "
            f"{statistics.median(cpus):.2f} s, nodes {statistics.median(nodes):.0f}, gap "
            f"{100 * statistics.median(gaps):.4f} % (max {100 * max(gaps):.4f} %), default's gap "
            f"median {100 * statistics.median(default_gaps):.4f} % (max "
            f"{100 * max(default_gaps):.4f} %); {load()}",
            flush=True,
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compare", action="store_true", help="exact vs exhaustive")
    parser.add_argument("--min-n", type=int, default=4)
    parser.add_argument("--max-n", type=int, default=9)
    parser.add_argument("--scale", action="store_true", help="n beyond the exhaustive reach")
    parser.add_argument("--sizes", default="10,11,12")
    parser.add_argument("--inventories", type=int, default=5)
    parser.add_argument("--time-limit", type=float, default=600.0, help="CPU s per run (0 = none)")
    args = parser.parse_args()
    if not (args.compare or args.scale):
        parser.error("choose --compare and/or --scale")
    if args.compare:
        compare(args.min_n, args.max_n)
    if args.scale:
        scale([int(v) for v in args.sizes.split(",")], args.inventories, args.time_limit)


if __name__ == "__main__":
    main()
