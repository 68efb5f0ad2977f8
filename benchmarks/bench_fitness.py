"""Fitness evaluations per second at n = 30 on one core (issue 2's planner benchmark).

Prints the median over --repeats runs of:
  * the vectorised closed form from positions (fitness.evaluate_positions),
  * from integer cells (fitness.evaluate_cells, what the optimizers use),
  * with AIM decoding included (structure.aims_to_cells + evaluate_cells),
  * a plain numpy reference: batched SVD of D_bar (P, 3, 3n) -- the obvious vectorisation.
Target: >= 2e6 evaluations/s from positions. Run: python benchmarks/bench_fitness.py

``--baseline COMMIT`` also times the fitness module of another commit (e.g. 9c823c4) on the same
layouts in the same process, the two interleaved run by run, and prints both rates and their
ratio (wall and process CPU time): a comparison that holds on a shared machine. The old module is
extracted with ``git archive`` into a temporary package and must import on its own (as at
9c823c4, whose fitness needs only numpy and its own package).
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, as the issue asks
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import importlib  # noqa: E402
import io  # noqa: E402
from pathlib import Path  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tarfile  # noqa: E402
import tempfile  # noqa: E402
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


def load_baseline(commit, root):
    """The fitness module of ``commit``, imported as package ``modquad_opt_baseline``."""
    repo = Path(__file__).resolve().parents[1]
    archive = subprocess.run(
        ["git", "-C", str(repo), "archive", commit, "src/modquad_opt/modquad_opt"],
        check=True,
        capture_output=True,
    ).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(root, filter="data")
    package = Path(root) / "modquad_opt_baseline"
    (Path(root) / "src" / "modquad_opt" / "modquad_opt").rename(package)
    sys.path.insert(0, str(root))
    return importlib.import_module("modquad_opt_baseline.fitness")


def compare(baseline, modules, positions, cells, repeats):
    """Rates of this tree's and the baseline's evaluate_positions / evaluate_cells, interleaved."""
    current = sys.modules["modquad_opt.model.fitness"]
    models = {
        "this tree": current.FitnessModel.from_modules(modules),
        "baseline": baseline.FitnessModel.from_modules(modules),
    }
    modules_by_name = {"this tree": current, "baseline": baseline}
    rows = {"from positions": positions, "from cells": cells}
    times = {(name, row): ([], []) for name in models for row in rows}
    for run in range(repeats):
        for row, data in rows.items():
            # alternate which goes first, so neither always runs on a warmed cache
            for name, model in list(models.items())[:: 1 if run % 2 else -1]:
                module = modules_by_name[name]
                function = (
                    module.evaluate_positions if row == "from positions" else module.evaluate_cells
                )
                wall, cpu = time.perf_counter(), time.process_time()
                function(data, model)
                times[name, row][0].append(time.perf_counter() - wall)
                times[name, row][1].append(time.process_time() - cpu)
    count = len(positions)
    for row in rows:
        rates = {}
        for name in models:
            wall, cpu = (float(np.median(t)) for t in times[name, row])
            rates[name] = (count / wall, count / cpu)
            print(
                f"  {row:15s} {name:10s} {count / wall:12.3e} evaluations/s wall  "
                f"{count / cpu:12.3e} per CPU s"
            )
        (wall, cpu), (old_wall, old_cpu) = rates["this tree"], rates["baseline"]
        print(
            f"  {row:15s} this tree / baseline: {wall / old_wall:.2f}x (wall), "
            f"{cpu / old_cpu:.2f}x (CPU)"
        )


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--population", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--baseline", metavar="COMMIT", help="also time this commit's fitness module (same run)"
    )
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
    if args.baseline:
        with tempfile.TemporaryDirectory() as root:
            baseline = load_baseline(args.baseline, root)
            print(
                f"against {args.baseline} in the same process, interleaved, median of "
                f"{args.repeats} runs each (load average {os.getloadavg()[0]:.2f}):"
            )
            compare(baseline, modules, positions, cells, args.repeats)


if __name__ == "__main__":
    main()
