"""Benchmark of the paper's GA (Alg. 1) and its crossover (Alg. 3).

Prints, per inventory and preset, the medians over seeds of: wall time and CPU time of a full
run (until Alg. 1 stops), final fitness, generations, fitness evaluations, and how the run's
time splits between crossover, fitness evaluation and the rest. Then the per-child cost of
the batched crossover (GA-shaped batches: TSize sources x CSize children) against the
per-chromosome reference of Alg. 3, on the same evolved sources.

The machine may be shared: compare figures as ratios within one run; CPU time (process_time)
is less disturbed by other processes than wall time.

Usage::

    PYTHONPATH=src/modquad_opt python benchmarks/bench_ga.py [--seeds 3] [--cases case1 case2]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from modquad_common.inventory import load_inventory
from modquad_common.structure import tree_to_aim
from modquad_opt.model.fitness import evaluate_cells, FitnessModel
from modquad_opt.search import ga as ga_module
from modquad_opt.search import tree_ops
from modquad_opt.search.ga import PRESETS, run_ga
from modquad_opt.search.tree_ops import chain_population, crossover_children, crossover_reference


class _Timed:
    """Wraps a function of the GA module and sums its CPU time."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.function = getattr(ga_module, name)
        self.seconds = 0.0

    def __enter__(self):
        def timed(*args, **kwargs):
            start = time.process_time()
            try:
                return self.function(*args, **kwargs)
            finally:
                self.seconds += time.process_time() - start

        setattr(ga_module, self.name, timed)
        return self

    def __exit__(self, *exc) -> None:
        setattr(ga_module, self.name, self.function)


def bench_runs(model: FitnessModel, case: str, preset: str, seeds: int) -> None:
    rows = []
    for seed in range(seeds):
        with _Timed("crossover_children") as cross, _Timed("evaluate_cells") as fit:
            wall, cpu = time.perf_counter(), time.process_time()
            result = run_ga(model, PRESETS[preset], np.random.default_rng(seed))
            wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        rows.append(
            (
                wall,
                cpu,
                result.fitness,
                result.generations,
                result.evaluations,
                cross.seconds,
                fit.seconds,
                result.stopped_by,
            )
        )
    med = lambda k: statistics.median(r[k] for r in rows)  # noqa: E731
    stops = ",".join(sorted({r[7] for r in rows}))
    print(
        f"{case:6s} {preset:4s} n={model.n:3d} seeds={seeds}  "
        f"wall {med(0):6.2f} s  cpu {med(1):6.2f} s  "
        f"fitness {med(2):10.3f}  generations {med(3):5.0f}  evaluations {med(4):8.0f}  "
        f"cpu split: crossover {med(5):5.2f} s, fitness {med(6):5.2f} s, "
        f"rest {med(1) - med(5) - med(6):5.2f} s  "
        f"[{stops}]"
    )
    print(f"{'':12s} per seed: " + "; ".join(f"{r[0]:.2f} s {r[2]:.3f} g{r[3]}" for r in rows))


def bench_crossover(model: FitnessModel, case: str, repeats: int = 3) -> None:
    rng = np.random.default_rng(123)
    # Sources: tournament-sized sample of a population evolved by 20 GA2-like generations.
    cells, parent = chain_population(model.n, 1000, rng)
    for _ in range(20):
        fit = evaluate_cells(cells, model).fitness
        best = np.argsort(-fit, kind="stable")[:100]
        kids, kid_parent = crossover_children(
            cells[best], parent[best], np.repeat(np.arange(100), 30), rng
        )
        pool_fit = np.concatenate([fit, evaluate_cells(kids, model).fitness])
        keep = np.argsort(-pool_fit, kind="stable")[:1000]
        cells = np.concatenate([cells, kids])[keep]
        parent = np.concatenate([parent, kid_parent])[keep]
    sources = rng.choice(1000, size=100, replace=False)
    which = np.repeat(np.arange(100), 30)
    batched = []
    for _ in range(repeats):
        start = time.process_time()
        crossover_children(cells[sources], parent[sources], which, rng)
        batched.append((time.process_time() - start) / which.size * 1e6)
    aims = [tree_to_aim(cells[s], parent[s]) for s in sources]
    reference = []
    for _ in range(repeats):
        start = time.process_time()
        for aim in aims:
            for _ in range(3):
                crossover_reference(aim, rng)
        reference.append((time.process_time() - start) / (3 * len(aims)) * 1e6)
    b, r = statistics.median(batched), statistics.median(reference)
    # Share of single attempts that are feasible (Alg. 3 retries the rest).
    feasible, _, _ = tree_ops._attempt(
        tree_ops._Sources(cells[sources], parent[sources]), which, rng
    )
    print(
        f"{case:6s} crossover cpu per child (median of {repeats}): batched {b:7.2f} us "
        f"(100 sources x 30 children)  reference {r:8.1f} us  ratio {r / b:6.0f}x  "
        f"attempt acceptance {feasible.mean():.2f}"
    )
    start = time.process_time()
    for _ in range(repeats):
        evaluate_cells(cells, model)
    per = (time.process_time() - start) / (repeats * cells.shape[0]) * 1e6
    print(f"{case:6s} evaluate_cells cpu per layout: {per:6.2f} us (batch of {cells.shape[0]})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--cases", nargs="+", default=["case1", "case2"])
    parser.add_argument("--presets", nargs="+", default=["ga1", "ga2"], choices=sorted(PRESETS))
    args = parser.parse_args()
    for case in args.cases:
        model = FitnessModel.from_modules(load_inventory(case))
        bench_crossover(model, case)
        for preset in args.presets:
            bench_runs(model, case, preset, args.seeds)


if __name__ == "__main__":
    main()
