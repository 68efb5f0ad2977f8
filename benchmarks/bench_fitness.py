"""Fitness evaluations per second at n = 30 on one core (issue 2's planner benchmark).

Prints the median over --repeats runs of:
  * the vectorised closed form from positions (fitness.evaluate_positions),
  * from integer cells (fitness.evaluate_cells, what the optimizers use),
  * with AIM decoding included (structure.aims_to_cells + evaluate_cells),
  * a plain numpy reference: batched SVD of D_bar (P, 3, 3n) -- the obvious vectorisation.
Target: >= 2e6 evaluations/s from positions. Run: python benchmarks/bench_fitness.py
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, as the issue asks
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
from pathlib import Path  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / "modquad_opt"))

from modquad_common.geometry import skew  # noqa: E402
from modquad_common.inventory import load_inventory  # noqa: E402
from modquad_common.structure import (  # noqa: E402
    aims_to_cells,
    canonical_aim,
    positions_from_cells,
    random_layout,
    total_inertia,
)
from modquad_opt.model.fitness import (  # noqa: E402
    evaluate_cells,
    evaluate_positions,
    FitnessModel,
)


def svd_reference(positions, model):
    if positions.shape[-1] == 2:
        positions = np.concatenate([positions, np.zeros(positions.shape[:-1] + (1,))], axis=-1)
    j = total_inertia(positions, model.masses, model.inertias)  # (P, 3, 3)
    d_hat = skew(positions).transpose(0, 2, 1, 3).reshape(positions.shape[0], 3, -1)  # (P, 3, 3n)
    sigma = np.linalg.svd(np.linalg.solve(j, d_hat), compute_uv=False)
    return -model.lambda1 * sigma[:, 0] / sigma[:, -1] - model.lambda2 / sigma[:, -1] ** 2


def rate(function, count, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return count / float(np.median(times)), float(np.median(times))


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--population", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    modules = load_inventory("case1")
    model = FitnessModel.from_modules(modules)
    rng = np.random.default_rng(0)
    n = model.n
    base = np.stack([random_layout(n, rng) for _ in range(2000)])
    cells = base[rng.integers(0, len(base), args.population)]
    cells = np.take_along_axis(
        cells, np.argsort(rng.random((args.population, n)), axis=1)[..., None], axis=1
    )
    positions = positions_from_cells(cells, model.masses, model.module_size)[..., :2].copy()
    aims = np.stack([canonical_aim(c) for c in cells[:20_000]])
    reference_count = 20_000
    print(f"n = {n}, population {args.population}, median of {args.repeats} runs, one thread")
    rows = [
        (
            "closed form from positions",
            lambda: evaluate_positions(positions, model),
            args.population,
        ),
        ("closed form from cells", lambda: evaluate_cells(cells, model), args.population),
        (
            "AIM decode + closed form",
            lambda: evaluate_cells(aims_to_cells(aims), model),
            len(aims),
        ),
        (
            "plain numpy batched SVD",
            lambda: svd_reference(positions[:reference_count], model),
            reference_count,
        ),
    ]
    results = {}
    for name, function, count in rows:
        per_second, seconds = rate(function, count, args.repeats)
        results[name] = per_second
        print(
            f"  {name:30s} {per_second:12.3e} evaluations/s  ({seconds * 1e3:8.1f} ms for {count})"
        )
    check = evaluate_positions(positions[:1000], model).fitness
    ref = svd_reference(np.concatenate([positions[:1000], np.zeros((1000, n, 1))], axis=2), model)
    finite = np.isfinite(ref)
    print(
        "  max relative difference closed form vs SVD: "
        f"{np.max(np.abs(check[finite] / ref[finite] - 1)):.2e}"
    )
    print(
        "  speed-up over batched SVD: "
        f"{results['closed form from positions'] / results['plain numpy batched SVD']:.1f}x"
    )


if __name__ == "__main__":
    main()
