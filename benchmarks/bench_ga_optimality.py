"""GA vs the exact optimum for small heterogeneous inventories (the paper's Fig. 7 question).

For n = 5..7 (inventory masses U(1, 5.5) kg from module_model.random_inventory with seed 100 + n,
the same inventories as src/modquad_opt/test/test_ga_vs_exhaustive.py) runs the exhaustive
baseline once and GA2 (and GA1 with --ga1), and the default optimizer (hover constraint off),
for --seeds seeds each; prints how often each reaches the global optimum (rtol 1e-9), the median
and worst relative fitness gap, and the median wall time.

Run: python benchmarks/bench_ga_optimality.py [--seeds 20] [--ga1]
"""

import argparse
from pathlib import Path
import sys
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / "modquad_opt"))

from modquad_common.module_model import random_inventory  # noqa: E402
from modquad_opt.model.fitness import FitnessModel  # noqa: E402
from modquad_opt.search.exhaustive import ExhaustiveSettings, run_exhaustive  # noqa: E402
from modquad_opt.search.ga import PRESETS, run_ga  # noqa: E402
from modquad_opt.search.iterated_local_search import (  # noqa: E402
    LocalSearchSettings,
    run_iterated_local_search,
)


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--ga1", action="store_true", help="also run GA1 (3x slower)")
    parser.add_argument("--sizes", type=int, nargs="+", default=[5, 6, 7])
    args = parser.parse_args()
    methods = {"ga2": lambda m, rng: run_ga(m, PRESETS["ga2"], rng)}
    if args.ga1:
        methods["ga1"] = lambda m, rng: run_ga(m, PRESETS["ga1"], rng)
    methods["default"] = lambda m, rng: run_iterated_local_search(
        m, LocalSearchSettings(hover_constraint=False), rng
    )
    print(
        f"{'n':>2} {'method':8} {'hits':>7} {'median gap':>11} {'worst gap':>10} "
        f"{'median s':>9}   exhaustive s"
    )
    for n in args.sizes:
        model = FitnessModel.from_modules(
            random_inventory(n, np.random.default_rng(100 + n), module_size=0.4)
        )
        start = time.perf_counter()
        optimum = run_exhaustive(model, ExhaustiveSettings())
        exhaustive_time = time.perf_counter() - start
        for name, run in methods.items():
            gaps, times = [], []
            for seed in range(args.seeds):
                start = time.perf_counter()
                result = run(model, np.random.default_rng(seed))
                times.append(time.perf_counter() - start)
                gaps.append(abs(result.fitness - optimum.fitness) / abs(optimum.fitness))
            gaps = np.array(gaps)
            hits = int(np.sum(gaps <= 1e-9))
            print(
                f"{n:2d} {name:8} {hits:3d}/{args.seeds:<3d} "
                f"{np.median(gaps):11.2e} {gaps.max():10.2e} "
                f"{np.median(times):9.3f}   {exhaustive_time:.3f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
