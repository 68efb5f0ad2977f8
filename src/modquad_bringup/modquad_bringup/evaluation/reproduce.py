"""Run the whole evaluation and write ``docs/results.md`` with its PNG figures.

    python -m modquad_bringup.evaluation.reproduce [--quick] [--output-dir docs]

(what ``bash ros2_ws/reproduce.sh [--quick]`` runs). ``--quick`` is the CI smoke test: fewer
seeds, shorter flights and smaller n; the document has the same sections and complete tables.
Every number in the document is computed by this run; the seeds are printed in it.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator, Sequence
import contextlib
from dataclasses import replace
import os
from pathlib import Path
import pickle
import resource
import sys
import time

import numpy as np

from modquad_common.inventory import load_inventory

from . import fault_tolerance, figures, raw_data, report, study
from .handoff import Plan, RunEnvironment, StudyResults
from .scheduling import (
    dask_scheduler,
    DaskScheduler,
    parse_scheduler,
    SchedulerError,
    Workers,
)

#: The full run. Three noise seeds per flight (five before issue 18): Table I now comes from
#: three GA seeds (about 2.7 times the structures), and the run must fit a shared 2-core machine;
#: fixed before the run, not from its results.
FULL = Plan(
    mode="full",
    convergence_seeds=(1, 2, 3, 4, 5),
    table_ga_seeds=(1, 2, 3),
    random_layout_seed=7,
    noise_seeds=(0, 1, 2),
    flight_duration=30.0,
    optimality_sizes=(4, 5, 6, 7, 8, 9),
    inventories_per_n={4: 5, 5: 5, 6: 5, 7: 5, 8: 5, 9: 3},
    seeds_per_inventory={4: 4, 5: 4, 6: 4, 7: 4, 8: 4, 9: 3},
    large=((30, "case1"), (37, "case2"), (50, "random:50"), (100, "random:100")),
    large_seeds=(0, 1, 2),
)

QUICK = Plan(
    mode="quick",
    convergence_seeds=(1, 2),
    table_ga_seeds=(1, 2),
    random_layout_seed=7,
    noise_seeds=(0, 1),
    flight_duration=10.0,
    optimality_sizes=(4, 5, 6, 7),
    inventories_per_n={4: 2, 5: 2, 6: 2, 7: 2},
    seeds_per_inventory={4: 2, 5: 2, 6: 2, 7: 2},
    large=((30, "case1"), (37, "case2")),
    large_seeds=(0,),
)


#: Seed of the fixed sample of modules killed in flight (with the structure index).
FAULT_SAMPLE_SEED = 18


def _log(message: str) -> None:
    print(f"[reproduce] {message}", file=sys.stderr, flush=True)


@contextlib.contextmanager
def _timed(timings: dict[str, float], name: str) -> Iterator[None]:
    """Log a section and record its wall time (s) in ``timings``."""
    start = time.perf_counter()
    _log(f"{name} ...")
    yield
    timings[name] = time.perf_counter() - start
    _log(f"{name}: {timings[name]:.1f} s")


def run_all(plan: Plan, jobs: Workers = 1) -> StudyResults:
    """Every study of ``plan`` (flights and Fig. 7 in ``jobs`` processes or on a Dask
    cluster, :mod:`.scheduling`).
    """
    if isinstance(jobs, DaskScheduler):
        environment = replace(RunEnvironment.here(jobs.workers), scheduler=jobs.description)
    else:
        environment = RunEnvironment.here(jobs)
    timings: dict[str, float] = {}
    start = time.perf_counter()
    with _timed(timings, "Fig. 3"):
        five = study.five_module_layouts(load_inventory("five_equal"))
    with _timed(timings, "Fig. 5"):
        convergence = tuple(
            study.convergence(name, load_inventory(name), plan.convergence_seeds)
            for name in ("case1", "case2")
        )
    with _timed(timings, "Table I structures"):
        structures, planned = study.replicated_structures(
            load_inventory("case1"), plan.table_ga_seeds, plan.random_layout_seed
        )
    flown = [s.structure for s in structures + planned]
    traced = report.fig6_indices(structures, plan.fig6_structures)
    regimes, missing = study.available_regimes()
    flights = []
    for regime in regimes:
        with _timed(timings, f"Table I regime {regime.key}"):
            flights.append(
                study.fly_regime(
                    regime, flown, plan.noise_seeds, plan.flight_duration, traced, jobs
                )
            )
    with _timed(timings, "fault tolerance"):
        tolerance = tuple(fault_tolerance.single_loss_tolerance(s) for s in flown)
        first_seed = plan.table_ga_seeds[0]
        chosen = [
            k for k, s in enumerate(structures) if s.ga_seed is None or s.ga_seed == first_seed
        ]
        dead = []
        for regime in regimes:
            if regime.key not in study.FAULT_REGIMES:
                continue
            picks = [
                fault_tolerance.flown_modules(
                    tolerance[k],
                    np.random.default_rng([FAULT_SAMPLE_SEED, k]),
                    study.FLOWN_FAULTS_PER_STRUCTURE,
                )
                for k in chosen
            ]
            flights_here = study.fly_dead_modules(
                regime,
                [flown[k] for k in chosen],
                picks,
                plan.noise_seeds[0],
                plan.flight_duration,
                jobs,
            )
            dead += [replace(f, structure=chosen[f.structure]) for f in flights_here]
    sizes = plan.optimality_sizes
    with _timed(timings, f"Fig. 7 (n = {min(sizes)}..{max(sizes)})"):
        optimality_rows, exhaustive_times = study.optimality(
            plan.optimality_sizes,
            plan.inventories_per_n.__getitem__,
            plan.seeds_per_inventory.__getitem__,
            jobs,
        )
    with _timed(timings, "Fig. 7 (large n)"):
        large = study.large_n(plan.large, plan.large_seeds, jobs)
    timings["total"] = time.perf_counter() - start
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return StudyResults(
        plan=plan,
        environment=replace(environment, load_end=os.getloadavg()[0]),
        five=tuple(five),
        convergence=convergence,
        structures=tuple(structures),
        planned=tuple(planned),
        regimes=tuple(flights),
        regimes_missing=missing,
        optimality_rows=tuple(optimality_rows),
        exhaustive_times=exhaustive_times,
        large=tuple(large),
        timings=timings,
        timings_cpu=own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime,
        tolerance=tolerance,
        dead_module_flights=tuple(dead),
    )


def write(results: StudyResults, output_dir: Path, rendered_again: bool = False) -> Path:
    """``results.md`` and ``results/*.png`` of ``results`` into ``output_dir``
    (``rendered_again``: from a saved run, by ``--render``; the document says so).
    """
    figure_dir = output_dir / "results"
    figure_dir.mkdir(parents=True, exist_ok=True)
    paths = {
        "fig3": figures.fig3(results.five, figure_dir / "fig3_five_modules.png"),
        "fig5": figures.fig5(
            results.convergence,
            results.plan.layout_generations,
            figure_dir / "fig5_convergence.png",
        ),
        "structures": figures.structures_overview(
            results.flown, figure_dir / "table1_structures.png"
        ),
        "fig7": figures.fig7(
            results.optimality_rows, results.large, figure_dir / "fig7_time_optimality.png"
        ),
    }
    if results.regimes:
        paths["scatter"] = figures.fig_fitness_vs_energy(
            results.regimes,
            results.flown,
            figure_dir / "table1_fitness_vs_flight.png",
        )
        for regime in results.regimes:
            paths[f"fig6_{regime.regime.key}"] = figures.fig6(
                regime,
                results.flown,
                figure_dir / f"fig6_regime_{regime.regime.key}.png",
            )
    raw_data.write_raw_data(
        figure_dir,
        results.flown,
        len(results.structures),
        results.regimes,
        results.plan.flight_duration,
        study.TAKEOFF,
    )
    raw_data.write_study_inputs(figure_dir, results.plan, results.regimes, study.TAKEOFF)
    rows = raw_data.read_flights(figure_dir)
    document = output_dir / "results.md"
    document.write_text(
        report.markdown(
            results,
            {k: v.relative_to(output_dir) for k, v in paths.items()},
            rows,
            rendered_again,
        )
    )
    return document


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="reproduce", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--quick", action="store_true", help="CI smoke test: fewer seeds, shorter flights, small n"
    )
    parser.add_argument(
        "--output-dir", default="docs", help="where results.md and results/*.png go (default docs)"
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=min(2, os.cpu_count() or 1),
        help="processes for the flights (default: min(2, CPUs)); results do not depend on it",
    )
    parser.add_argument(
        "--render",
        metavar="PICKLE",
        help="write the document from the study results a previous run saved "
        "(results/study.pickle) instead of running the study",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the flights and Fig. 7 on Dask distributed: local:N (a LocalCluster of N "
        "worker processes) or a scheduler address (tcp://host:8786); needs the optional "
        "extra ros2_ws/requirements-cluster.txt. Default: --jobs local processes",
    )
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error("--jobs must be >= 1")
    if args.scheduler:
        try:
            parse_scheduler(args.scheduler)
        except SchedulerError as error:
            parser.error(str(error))
    output_dir = Path(args.output_dir)
    if args.render:
        with open(args.render, "rb") as stream:
            results = pickle.load(stream)  # noqa: S301 -- a file this program wrote
        plan = results.plan
    else:
        plan = QUICK if args.quick else FULL
        if args.scheduler:
            with dask_scheduler(args.scheduler) as scheduler:
                results = run_all(plan, scheduler)
        else:
            results = run_all(plan, args.jobs)
        # Saved before the document, so a report change can be re-rendered with --render.
        (output_dir / "results").mkdir(parents=True, exist_ok=True)
        with open(output_dir / "results" / "study.pickle", "wb") as stream:
            pickle.dump(results, stream)
    document = write(results, output_dir, rendered_again=bool(args.render))
    _log(f"wrote {document} ({plan.mode} run, {results.timings['total']:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
