"""The paper's Table I on modquad: structures along GA1's convergence flown on a 6-DoF trajectory.

Plans case1 with GA1 (seed --seed), takes its best layout after generations 10, 20, 40 and the
last (the paper's G(10), G(20), G(40), G(80)), plus the default optimizer's result, and flies each
in the ROS-free closed loop (modquad_bringup.runner: simulator core + hierarchical controller,
noise on, seeds 0..--flights-1) on the SixDof trajectory, starting trimmed on the reference. Prints
fitness, the thrust energy index sum ||T||^2 over the flight (N^2), and position / attitude RMS
errors (medians over the flights).

Run: python benchmarks/bench_table1.py [--seed 1] [--duration 20] [--flights 3]
"""

import argparse
import os
from pathlib import Path
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
for package in ("modquad_opt", "modquad_sim", "modquad_ctrl"):
    sys.path.insert(0, str(ROOT / "src" / package))

from modquad_bringup.runner import run, RunConfig  # noqa: E402
from modquad_common.inventory import load_inventory  # noqa: E402
from modquad_common.structure import FlightStructure  # noqa: E402
from modquad_ctrl.trajectories import SixDof  # noqa: E402
from modquad_opt.planner import plan, PlannerSettings  # noqa: E402


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--inventory", default="case1")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--duration", type=float, default=20.0, help="s of sim time per flight")
    parser.add_argument("--flights", type=int, default=3, help="noise seeds per structure")
    args = parser.parse_args()
    modules = load_inventory(args.inventory)
    ga = plan(modules, PlannerSettings(method="ga1", seed=args.seed))
    default = plan(
        modules, PlannerSettings(method="default", seed=args.seed, hover_constraint=False)
    )
    last = len(ga.best_cells_history) - 1
    picks = [(f"GA1 G({g})", g) for g in (10, 20, 40) if g < last] + [
        (f"GA1 G({last}) final", last)
    ]
    rows = [
        (
            name,
            ga.best_fitness_history[g],
            FlightStructure(modules, ga.best_cells_history[g], ga.structure.module_size),
        )
        for name, g in picks
    ]
    rows.append(("default", default.fitness, default.structure))
    trajectory = SixDof(center=(0.0, 0.0, 1.0))
    config = RunConfig(duration=args.duration)
    print(
        f"{args.inventory}: GA1 seed {args.seed} ({last} generations), "
        f"SixDof for {args.duration} s, "
        f"medians over {args.flights} noise seeds"
    )
    print(
        f"{'structure':18} {'fitness':>10} {'sum ||T||^2 (1e6 N^2)':>22} "
        f"{'pos RMS (m)':>12} {'att RMS (rad)':>14}"
    )
    for name, fitness, structure in rows:
        results = [
            run(structure, trajectory, config, np.random.default_rng(k))
            for k in range(args.flights)
        ]
        energy = np.median([r.thrust.energy_index for r in results]) / 1e6
        position = np.median([r.tracking.position_rms for r in results])
        attitude = np.median([r.tracking.attitude_rms for r in results])
        print(
            f"{name:18} {fitness:10.2f} {energy:22.4f} {position:12.5f} {attitude:14.6f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
