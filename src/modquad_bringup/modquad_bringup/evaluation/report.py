"""``docs/results.md`` from the data of one reproduce run: every number is formatted from the
run's results; the fixed parts (regimes, metric definitions, the paper's own figures) are text.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
import json
import math
from pathlib import PurePath
from typing import Any

import numpy as np
import numpy.typing as npt

from modquad_common.inventory import load_inventory
from modquad_opt.model.fitness import structure_fitness

from . import criteria, study
from .flight_metrics import FlightFigures
from .flight_outcome import failed
from .handoff import StudyResults
from .permutation_test import spearman_permutation_test
from .rank_statistics import paired_neighbour_differences, spearman, spread
from .uncertainty import (
    correlate,
    Correlation,
    correlation_text,
    regime_matrix,
    without_failed_text,
)

#: Raw rows of one run (:mod:`.raw_data`): (flights, structures).
RawRows = tuple[Sequence[Mapping[str, Any]], Sequence[Mapping[str, Any]]]

#: A figure of a flight (one number from its FlightFigures).
Metric = Callable[[FlightFigures], float]
#: Figure key -> its path relative to results.md.
FigurePaths = Mapping[str, PurePath]

#: The paper's Table I (Case 1): fitness, sum ||T||^2 (1e7), position RMS (m), attitude RMS (rad).
PAPER_TABLE1 = (
    ("G(10)", -1332.9, 5.8587, 0.1889, 0.1693),
    ("G(20)", -1164.9, 5.8521, 0.1883, 0.1407),
    ("G(40)", -1050.0, 5.8432, 0.1878, 0.1221),
    ("G(80)", -987.8, 5.8401, 0.1874, 0.1171),
)

#: (column title, unit, value of a FlightFigures)
METRICS: tuple[tuple[str, str, Metric], ...] = (
    ("E, per-sample sum", "1e6 N^2", lambda f: f.energy.total_sum / 1e6),
    ("E, time integral", "N^2 s", lambda f: f.energy.total_integral),
    ("hover part", "N^2 s", lambda f: f.energy.hover_integral),
    ("rest", "N^2 s", lambda f: f.energy.rest_integral),
    ("pos RMS with take-off", "m", lambda f: f.position_rms_all),
    ("pos RMS", "m", lambda f: f.position_rms),
    ("att RMS", "mrad", lambda f: 1e3 * f.attitude_rms),
    ("saturated samples", "", lambda f: float(f.saturated_samples)),
    (
        "lift-off",
        "s",
        lambda f: math.nan if f.lift_off_time is None else f.lift_off_time,
    ),
    ("over-limit commands", "", lambda f: float(f.over_limit_samples)),
    ("governor min", "", lambda f: f.governor_min_scale),
)
#: Metrics the objectives are compared on (item 6) and the paired differences are given for.
KEY_METRICS = ("E, time integral", "rest", "pos RMS", "att RMS")


def fig6_indices(structures: Sequence[study.SampledStructure], count: int) -> tuple[int, ...]:
    """Indices of ``count`` structures spread over the fitness order (worst and best included)."""
    order = np.argsort([s.fitness for s in structures])
    picks = np.unique(np.round(np.linspace(0, len(structures) - 1, count)).astype(int))
    return tuple(int(order[p]) for p in picks)


def _g(value: float, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "nan"
    if isinstance(value, float) and math.isinf(value):
        return "-inf" if value < 0 else "inf"
    return f"{value:.{digits}g}"


def _spread(values: npt.ArrayLike, digits: int = 4) -> str:
    s = spread(values)
    if s.low == s.high:
        return _g(s.median, digits)
    return f"{_g(s.median, digits)} [{_g(s.low, digits)}, {_g(s.high, digits)}]"


def _table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _matrix(
    result: study.RegimeResult, getter: Metric, count: int | None = None
) -> npt.NDArray[np.float64]:
    rows = result.figures if count is None else result.figures[:count]
    return np.array([[getter(f) for f in row] for row in rows])


def _failed_text(flights: Sequence[FlightFigures]) -> str:
    """Text "0" or e.g. "2/5 (never lifted)": the failed flights of one structure in one regime."""
    bad = [f.outcome for f in flights if failed(f.outcome)]
    if not bad:
        return "0"
    kinds = ", ".join(sorted(set(bad)))
    return f"**{len(bad)}/{len(flights)} ({kinds})**"


def _failed_mask(result: study.RegimeResult, count: int | None = None) -> npt.NDArray[np.bool_]:
    """(S,) structures of which some flight failed in ``result``."""
    rows = result.figures if count is None else result.figures[:count]
    return np.array([any(failed(f.outcome) for f in row) for row in rows], dtype=bool)


def _metric(name: str) -> Metric:
    return next(getter for title, _, getter in METRICS if title == name)


def _percent_spread(values: npt.ArrayLike) -> float:
    array = np.asarray(values, dtype=float)
    return float(100.0 * (array.max() - array.min()) / array.min())


# ----------------------------------------------------------------------------------- sections


def _header(results: StudyResults) -> str:
    plan, env, t = results.plan, results.environment, results.timings
    seeds = (
        f"GA convergence seeds {list(plan.convergence_seeds)}; Table I: GA1 seeds "
        f"{list(plan.table_ga_seeds)}, "
        f"default optimizer seeds {list(plan.table_ga_seeds)}, random-layout seed "
        f"{plan.random_layout_seed}, "
        f"noise seeds {list(plan.noise_seeds)} (numpy default_rng, the same for every structure); "
        f"Fig. 7: inventory seeds 1000 n + i, optimizer seeds 0.. per inventory; large n: seeds "
        f"{list(plan.large_seeds)}, random inventories random:SEED"
    )
    sections = ", ".join(
        f"{name} {seconds:.0f} s" for name, seconds in t.items() if name != "total"
    )
    return "\n".join(
        [
            "# modquad: the paper's evaluation, reproduced",
            "",
            "Generated by `bash ros2_ws/reproduce.sh"
            + (" --quick" if plan.mode == "quick" else "")
            + "` "
            f"(**{plan.mode} run**) on {env.date}: {env.machine}; Python {env.python}, "
            "numpy "
            f"{env.numpy}, scipy {env.scipy}, matplotlib {env.matplotlib}; "
            f"{env.jobs} worker process(es) ({env.scheduler}) for the flights and Fig. 7. "
            "Every number "
            "and "
            "figure below comes from that run; nothing is copied in except the paper's own "
            "figures, "
            "which are marked as such.",
            "",
            f"- Seeds: {seeds}.",
            f"- Wall time of the run: **{t['total']:.0f} s** ({sections}); CPU time of the run "
            f"and its worker processes {results.timings_cpu:.0f} s. 1-min load average "
            f"{env.load_start:.1f} at the start and {env.load_end:.1f} at "
            "the end: above the CPU count the machine was shared with other jobs, and every wall "
            "time here (planning times included) is longer than on an idle machine.",
            f"- CPU: numpy dispatches to {env.cpu_features or 'unknown'}. Seeded GA1 runs are "
            "**not bit-identical across CPU feature sets** in this build: the fitness sums of "
            "numpy / BLAS change their last bits with the SIMD width (AVX2 vs AVX-512), which "
            "flips close selection decisions, so on another CPU Fig. 5's case1 seeds and the "
            "Table I samples of a GA seed can differ (issue 18; a fixed-order fitness path for "
            "the selection decisions is not done yet; `python "
            "benchmarks/check_cpu_determinism.py` shows it on a machine). Every statistic here "
            "is over the structures this run sampled.",
            '- Specification: Su et al., "Flight Structure Optimization of Modular Reconfigurable '
            'UAVs" (`../shared/paper/`); figure numbers follow its source.',
        ]
    )


def _definitions(results: StudyResults) -> str:
    every = study.REGIMES + study.control_regimes(load_inventory("case1"))
    regimes = "\n".join(f"- **{r.key}. {r.title}.** {r.description}" for r in every)
    missing = (
        f"\n\n**Regimes c1, c2, d1, d2 are not run in this build:** {results.regimes_missing}. "
        "They are not replaced by anything else here."
        if results.regimes_missing
        else ""
    )
    return "\n".join(
        [
            "## Design of the flight study (fixed before any result was generated)",
            "",
            "The regimes, metrics, structures and seeds below are defined in code "
            "(`modquad_bringup/evaluation/study.py`, `flight_metrics.py`) and were committed "
            "before the first run; they were not changed after looking at the results.",
            "",
            "**Flights.** ROS-free closed loop (`modquad_bringup.runner`: the simulator core, RK4 "
            "at 1 kHz with module actuator lags and thrust saturation, and the hierarchical "
            "controller at "
            "100 Hz, measurement noise on). Every flight starts level at rest on the ground, 1 m "
            "below "
            f"the first reference point (so the first seconds are a take-off), and lasts "
            f"{results.plan.flight_duration:g} s. The take-off window is the first "
            f"{study.TAKEOFF:g} s. "
            f"Each structure is flown with the same noise seeds {list(results.plan.noise_seeds)} "
            "(paired). The controller flies the take-off with its flight phases (issue 15, "
            "`modquad_ctrl.flight_phases`): on the ground the attitude reference is level and "
            "its feed-forward off, the position reference climbs from where the structure is to "
            "the trajectory at no more than 0.5 m/s, and the trajectory's attitude and "
            "feed-forward are blended in over 1 s after lift-off; with thrust_limited the "
            "reference governor scales the acceleration feed-forward whenever the demand is out "
            "of reach; the integral action is on (integral_ratio 4/27).",
            "",
            "**Regimes.**",
            "",
            regimes + missing,
            "",
            "**Metrics** (per flight; the table gives the median over the noise seeds and the "
            "range "
            "[min, max]):",
            "",
            "- *E, per-sample sum*: sum_k sum_i T_i,k^2 over the control samples at 100 Hz from "
            "the end "
            "of the take-off window on (N^2; the paper's index, which scales with the sample "
            "rate).",
            "- *E, time integral*: the same times the sample period, N^2 s (rate-free).",
            "- *hover part*: per sample the minimum-norm energy ||pinv(W)_F R^T M g z||^2 of the "
            "wrench "
            "that compensates gravity in the structure frame at the flown attitude, integrated "
            "(N^2 s); "
            "*rest* = E - hover part: the tracking energy of forces and torques *including the "
            "force-torque cross term* (the minimum-norm energy is a quadratic form; where the "
            "module "
            "centroid is off the mass centre its force-torque block is not zero, so the two parts "
            "are "
            "not independent).",
            "- *pos RMS with take-off*: over the whole flight; *pos RMS*: from the end of the "
            "take-off "
            "window on (m). *att RMS*: geodesic attitude error from the end of the take-off "
            "window on "
            "(mrad).",
            "- *saturated samples*: control samples (whole flight) in which some module's applied "
            "thrust is at its max thrust.",
            "- *lift-off*: the first time the true height is 0.05 m above its start (s). "
            "*over-limit commands*: control samples (whole flight) with a commanded thrust above "
            "the module's available max thrust + 1e-6 N (min_norm relies on the simulator's "
            "clipping, so its count is what was clipped). *governor min*: the smallest factor of "
            "the reference governor in the flight (1: it never slowed the reference; always 1 "
            "with min_norm, which has no governor).",
            "- *Spearman*: rank correlation of fitness with the median of each metric over the "
            "structures (-1: a higher fitness always flies with less of it). *Paired "
            "differences*: for "
            "neighbouring structures in fitness order, metric(better) - metric(worse) per noise "
            "seed, "
            "median [min, max] over the seeds.",
        ]
    )


def _fig3(results: StudyResults, paths: FigurePaths) -> str:
    layouts = results.five
    rows = [
        [k + 1, _g(layout.fitness, 6), _g(layout.condition, 4), _g(layout.sigma_min, 4)]
        for k, layout in enumerate(layouts)
    ]
    best, worst = layouts[0], layouts[-1]
    plus = sorted(map(tuple, (best.cells - best.cells.min(axis=0)).tolist()))
    is_plus = plus == [(0, 1), (1, 0), (1, 1), (1, 2), (2, 1)]
    is_chain = (
        not np.isfinite(worst.fitness)
        and min(len(set(worst.cells[:, 0].tolist())), len(set(worst.cells[:, 1].tolist()))) == 1
    )
    return "\n".join(
        [
            "## Fig. 3: layouts of five equal modules",
            "",
            f"All {len(layouts)} layouts of the `five_equal` inventory (five 2 kg modules) up to "
            "rotation and reflection (the free pentominoes: those moves keep the fitness of "
            "equal, "
            "xy-isotropic modules), ranked by fitness (lambda1 = lambda2 = 1, l = 0.4 m). "
            f"Best: {'the plus shape' if is_plus else 'NOT the plus shape'} "
            f"({_g(best.fitness, 6)}); "
            "worst: "
            + ("the chain, -inf (collinear, under-actuated)" if is_chain else "not the chain")
            + ", "
            "as in the paper.",
            "",
            f"![Fig. 3]({paths['fig3']})",
            "",
            _table(["rank", "fitness", "cond(D_bar)", "sigma_min (1/(kg m))"], rows),
        ]
    )


def _first_time_to(timeline: Sequence[tuple[float, float]], target: float) -> float:
    for elapsed, fitness in timeline:
        if fitness >= target:
            return elapsed
    return float("nan")


def _fig5(results: StudyResults, paths: FigurePaths) -> str:
    rows, generation_rows = [], []
    for case in results.convergence:
        name, runs = case.inventory, case.runs
        ga1_final = float(np.median([r.result.fitness for r in runs["ga1"]]))
        for method in study.CONVERGENCE_METHODS:
            group = runs[method]
            extra = ""
            if method == "default":
                reach = [_first_time_to(r.timeline, ga1_final) for r in group]
                extra = _spread(reach, 3)
            rows.append(
                [
                    name,
                    method,
                    len(group),
                    _spread([r.result.fitness for r in group], 6),
                    _spread([r.generations for r in group], 3),
                    _spread([r.wall_time for r in group], 3),
                    extra or "—",
                ]
            )
        histories = study.padded_histories(runs["ga1"])
        cells = []
        for g in results.plan.layout_generations:
            cells.append(_spread(histories[:, g], 5) if g < histories.shape[1] else "—")
        last_values = [r.history[-1] for r in runs["ga1"]]
        g10 = histories[:, min(10, histories.shape[1] - 1)]
        span = 100.0 * float(np.median((g10 - np.array(last_values)) / np.array(last_values)))
        generation_rows.append([name, *cells, _spread(last_values, 5), _g(span, 3)])
    return "\n".join(
        [
            "## Fig. 5: convergence on case1 (n = 30) and case2 (n = 37)",
            "",
            f"GA1 and GA2 (the paper's Table II presets) and the default optimizer, seeds "
            f"{list(results.plan.convergence_seeds)}, hover constraint off for all three (the "
            "paper's GA "
            "has none). Top of each case: best fitness per generation, median and range over the "
            "seeds, and the default optimizer's best fitness against wall time; bottom: GA1's "
            "best "
            "layout (first seed) at generations 10, 20, 40 and the last, coloured by module mass.",
            "",
            f"![Fig. 5]({paths['fig5']})",
            "",
            _table(
                [
                    "case",
                    "method",
                    "seeds",
                    "final fitness",
                    "generations / rounds",
                    "wall time (s)",
                    "default: time to GA1's median final fitness (s)",
                ],
                rows,
            ),
            "",
            "GA1 best fitness at chosen generations (median [range] over the seeds):",
            "",
            _table(
                [
                    "case",
                    *[f"G({g})" for g in results.plan.layout_generations],
                    "last",
                    "G(10) over last, % (median)",
                ],
                generation_rows,
            ),
            "",
            "The paper reports case 1 converging to -1582.7 after 80 generations (its Sec. V-A "
            "text) "
            "but lists -987.8 for the same G(80) structure in its Table I -- the paper is "
            "inconsistent "
            "with itself; neither value is comparable with modquad's in absolute terms (module "
            "size, inertias and the fitness weights of the paper's modules are not given).",
        ]
    )


def _structures_section(results: StudyResults, paths: FigurePaths) -> str:
    rows = []
    for sampled in results.flown:
        s = sampled.structure
        reference = structure_fitness(s)
        hover = float(reference.hover_thrusts @ reference.hover_thrusts)
        rows.append(
            [
                sampled.label,
                sampled.source,
                _g(sampled.fitness, 6),
                _g(reference.condition, 4),
                _g(hover, 7),
                _g(reference.hover_margin, 4),
            ]
        )
    fitness = [s.fitness for s in results.structures]
    ratio = min(fitness) / max(fitness)
    return "\n".join(
        [
            "## Table I: the structures",
            "",
            f"{len(results.structures)} structures of case1 sampled along "
            f"{len(results.plan.table_ga_seeds)} GA1 runs (seeds "
            f"{list(results.plan.table_ga_seeds)}, labels s<seed>) at generations "
            f"{list(study.TABLE_GENERATIONS)} and "
            "their last, "
            "plus the default optimizer's layout of each seed (random valid layouts are added, "
            "from the first seed's sample only, when it does "
            f"not span the paper's worst/best fitness ratio {study.PAPER_FITNESS_RATIO:.3f}). "
            "Their "
            f"worst/best fitness ratio is **{ratio:.3f}** (paper: 1332.9/987.8 = 1.349). The last "
            f"{len(results.planned)} rows are layouts planned with the hover-energy term lambda3 "
            "> 0 "
            "(item 6); they are flown too but are left out of the fitness correlations of the "
            "regime "
            "tables (their paper fitness is not what they were optimised for).",
            "",
            f"![Table I structures]({paths['structures']})",
            "",
            _table(
                [
                    "structure",
                    "from",
                    "fitness",
                    "cond(D_bar)",
                    "hover energy E_hover (N^2)",
                    "hover margin (N)",
                ],
                rows,
            ),
        ]
    )


def _regime_section(results: StudyResults, result: study.RegimeResult, paths: FigurePaths) -> str:
    count = len(results.structures)
    labels = [s.label for s in results.flown]
    fitness = [s.fitness for s in results.flown]
    header = ["structure", "fitness", "failed flights"] + [
        f"{title} ({unit})" if unit else title for title, unit, _ in METRICS
    ]
    rows = []
    for s, label in enumerate(labels):
        rows.append(
            [label, _g(fitness[s], 6), _failed_text(result.figures[s])]
            + [
                _spread(
                    [getter(f) for f in result.figures[s]],
                    6 if "E" in title or title in ("hover part", "rest") else 4,
                )
                for title, _, getter in METRICS
            ]
        )
    bad = _failed_mask(result, count)
    correlation = [
        "**Spearman vs fitness**",
        f"({count} structures)",
        f"{int(bad.sum())} failed, ranked worst",
    ]
    for _, _, getter in METRICS:
        medians = np.median(_matrix(result, getter, count), axis=1)
        medians[bad] = math.inf
        rho = spearman(fitness[:count], medians)
        correlation.append("n/a (all equal)" if math.isnan(rho) else _g(rho, 3))
    rows.append(correlation)
    pair_rows = []
    matrices = {name: _matrix(result, _metric(name), count) for name in KEY_METRICS}
    differences = {name: paired_neighbour_differences(m) for name, m in matrices.items()}
    for p in range(count - 1):
        better_lower = []
        for name in KEY_METRICS:
            d = differences[name][p]
            better_lower.append(f"{_g(d.median, 3)} [{_g(d.low, 3)}, {_g(d.high, 3)}]")
        pair_rows.append(
            [f"{labels[p]} -> {labels[p + 1]}", _g(fitness[p + 1] - fitness[p], 4), *better_lower]
        )
    figure = f"fig6_{result.regime.key}"
    return "\n".join(
        [
            f"### Regime {result.regime.key}: {result.regime.title}",
            "",
            f"{result.regime.description} Flights: {len(labels)} structures x {len(result.seeds)} "
            "noise "
            f"seeds, {result.wall_time:.0f} s of wall time.",
            "",
            _table(header, rows),
            "",
            "Paired differences of neighbouring structures (fitness order, the better one minus "
            "the "
            "worse one, per noise seed; median [min, max] over the seeds):",
            "",
            _table(["pair", "fitness difference", *[f"{n}" for n in KEY_METRICS]], pair_rows),
            "",
            f"![Fig. 6, regime {result.regime.key}]({paths[figure]})",
        ]
    )


def _takeoff_criteria(results: StudyResults) -> str:
    """Issue 15's d2 criteria, flight by flight against d1 (:mod:`.criteria`)."""
    by_key = {r.regime.key: r for r in results.regimes}
    if "d1" not in by_key or "d2" not in by_key:
        return "## Take-off criteria of issue 15 (regime d2 against d1)\n\nNot run: no d1/d2."
    labels = [s.label for s in results.flown]
    d1, d2 = by_key["d1"], by_key["d2"]
    rows = criteria.takeoff_criteria(labels, d2.seeds, d2.figures, d1.figures)
    table = []
    for label in labels:
        mine = [r for r in rows if r.label == label]
        latest = max((math.inf if r.lift_off_time is None else r.lift_off_time) for r in mine)
        table.append(
            [
                label,
                "never" if math.isinf(latest) else f"{latest:.2f}",
                str(max(r.over_limit_samples for r in mine)),
                f"{max(r.ratio for r in mine):.3f}",
                f"{sum(r.passed for r in mine)}/{len(mine)}",
            ]
        )
    return "\n".join(
        [
            "## Take-off criteria of issue 15 (regime d2 against d1)",
            "",
            f"Fixed with the issue, before these flights: in d2 every structure x noise seed "
            f"lifts off within {criteria.LIFT_OFF_LIMIT:g} s, commands no thrust above a "
            "module's available max thrust over the whole flight, and has a position RMS (after "
            f"the take-off window) at most {criteria.RMS_RATIO_LIMIT:g} x that of the d1 flight "
            "of the same structure and seed (`modquad_bringup.evaluation.criteria`; "
            "`python benchmarks/check_takeoff_criteria.py` checks the same before a full run).",
            "",
            f"**{criteria.summary(rows)}.**",
            "",
            _table(
                [
                    "structure",
                    "latest lift-off (s)",
                    "most over-limit commands",
                    "largest pos RMS d2 / d1",
                    "flights meeting all three",
                ],
                table,
            ),
        ]
    )


def _objectives(results: StudyResults) -> str:
    every = results.flown
    objectives = {
        "paper fitness (lambda3 = 0)": [structure_fitness(s.structure).fitness for s in every]
    }
    for lambda3 in study.LAMBDA3_VALUES:
        objectives[f"fitness with lambda3 = {lambda3:g}"] = [
            structure_fitness(s.structure, lambda3=lambda3).fitness for s in every
        ]
    objectives["-E_hover alone"] = [
        -float(
            structure_fitness(s.structure).hover_thrusts
            @ structure_fitness(s.structure).hover_thrusts
        )
        for s in every
    ]
    rows = []
    for result in results.regimes:
        bad = _failed_mask(result)
        for name in KEY_METRICS:
            medians = np.median(_matrix(result, _metric(name)), axis=1)
            medians[bad] = math.inf  # failed flights rank worst
            rows.append(
                [result.regime.key, name]
                + [_g(spearman(values, medians), 3) for values in objectives.values()]
            )
    return "\n".join(
        [
            "## Beyond the paper: does an objective with the hover energy predict flight better?",
            "",
            "The planner has an optional third fitness term -lambda3 E_hover (E_hover: the "
            "minimum-norm hover thrust energy sum_i T_i^2 of the layout at level attitude, N^2; "
            "lambda3 in 1/N^2, default 0 = the paper's fitness; `modquad-plan --lambda3`, planner "
            "parameter `lambda3`, request field `lambda3` of srv/action PlanStructure with "
            "negative = "
            "the node's default). Over all "
            f"{len(every)} flown structures (the sampled ones and those planned with lambda3 in "
            f"{list(study.LAMBDA3_VALUES)}), the Spearman correlation of each objective with the "
            "median "
            "flight metric (more negative = the objective predicts less of it better):",
            "",
            _table(["regime", "metric", *objectives], rows),
        ]
    )


def _fig7(results: StudyResults, paths: FigurePaths) -> str:
    rows = []
    for n in sorted({r.n for r in results.optimality_rows}):
        group = [r for r in results.optimality_rows if r.n == n]
        row: list[object] = [
            n,
            len(group),
            len({r.inventory_seed for r in group}),
            _spread(results.exhaustive_times[n], 3),
        ]
        for method in study.HEURISTICS:
            gaps = np.array([r.gaps[method] for r in group])
            gaps = np.where(np.abs(gaps) < 1e-12, 0.0, gaps)  # rounding of equal optima
            row += [
                _g(float(np.median([r.times[method] for r in group])), 3),
                f"{_g(100 * float(np.median(gaps)), 2)} / {_g(100 * float(gaps.max()), 2)}",
                f"{int(np.sum(gaps <= 1e-9))}/{len(gaps)}",
            ]
        rows.append(row)
    header = ["n", "pairs", "inventories", "exhaustive time (s)"]
    for method in study.HEURISTICS:
        header += [f"{method} time (s)", f"{method} gap % median / worst", f"{method} optimal"]
    large_rows = []
    for large in results.large:
        cells: list[object] = [large.n, large.inventory]
        for method in study.HEURISTICS:
            cells += [_spread(large.times[method], 3), _spread(large.fitness[method], 6)]
        large_rows.append(cells)
    large_header = ["n", "inventory"]
    for method in study.HEURISTICS:
        large_header += [f"{method} time (s)", f"{method} fitness"]
    return "\n".join(
        [
            "## Fig. 7: planning time and optimality by n",
            "",
            "Heterogeneous inventories (masses U(1, 5.5) kg, inertias from the module model), "
            "one exhaustive run per inventory (every layout; symmetry cuts that keep the fitness "
            "exactly), GA1 / GA2 / default on each (inventory, seed) pair; hover constraint off "
            "for "
            "all; gap = (optimum - fitness) / |optimum|. The paper's Fig. 7 is on a 16-core "
            "desktop "
            "and gives no table; here the machine is the one named above.",
            "",
            f"![Fig. 7]({paths['fig7']})",
            "",
            _table(header, rows),
            "",
            f"Large n (seeds {list(results.plan.large_seeds)}, median [range]):",
            "",
            _table(large_header, large_rows),
        ]
    )


def _honest(results: StudyResults) -> str:
    """How the results differ from the paper, with the measured decomposition."""
    count = len(results.structures)
    fitness = np.array([s.fitness for s in results.structures])
    paper_energy = [row[2] for row in PAPER_TABLE1]
    paper_attitude = [row[4] for row in PAPER_TABLE1]
    lines = [
        "## How this differs from the paper, and why",
        "",
        f"The paper's Table I: energy spread G(10)..G(80) {_percent_spread(paper_energy):.2f} % "
        f"({min(paper_energy)}..{max(paper_energy)} x 1e7), position RMS 0.1874..0.1889 m "
        f"({_percent_spread([row[3] for row in PAPER_TABLE1]):.1f} %), attitude RMS ratio "
        "worst/best "
        f"{max(paper_attitude) / min(paper_attitude):.2f}, all four ordered by fitness.",
        "",
    ]
    ga_rows = [k for k, s in enumerate(results.structures) if s.in_paper_span]
    for result in results.regimes:
        energy = np.median(_matrix(result, _metric("E, time integral"), count), axis=1)
        hover = np.median(_matrix(result, _metric("hover part"), count), axis=1)
        rest = np.median(_matrix(result, _metric("rest"), count), axis=1)
        attitude = np.median(_matrix(result, _metric("att RMS"), count), axis=1)
        position = np.median(_matrix(result, _metric("pos RMS"), count), axis=1)
        saturated = np.median(_matrix(result, _metric("saturated samples"), count), axis=1)
        lines += [
            f"- **Regime {result.regime.key}** ({result.regime.title}): energy spread over the "
            f"{count} structures {_percent_spread(energy):.3f} % "
            + (
                f"({_percent_spread(energy[ga_rows]):.3f} % over G(10)..last + default of each GA "
                "seed, the paper's span), "
                if len(ga_rows) >= 2
                else ""
            )
            + f"Spearman(fitness, E) {_g(spearman(fitness, energy), 3)}. The hover part is "
            f"{100 * float(np.median(hover / energy)):.1f} % of the energy and spreads by "
            f"{hover.max() - hover.min():.4g} N^2 s with Spearman(fitness, hover part) "
            f"{_g(spearman(fitness, hover), 3)}; the rest spreads by "
            f"{rest.max() - rest.min():.4g} N^2 s "
            f"with Spearman {_g(spearman(fitness, rest), 3)}. Attitude RMS worst/best "
            f"{attitude.max() / attitude.min():.3f} (Spearman "
            f"{_g(spearman(fitness, attitude), 3)}), "
            f"position RMS spread {_percent_spread(position):.2f} % (Spearman "
            f"{_g(spearman(fitness, position), 3)}); median saturated samples up to "
            f"{saturated.max():g}.",
        ]
    lines += [
        "",
        "What the decomposition says: the fitness is the thrust needed per unit angular "
        "acceleration (its 1/sigma_min(D_bar)^2 term) and the attitude conditioning; it does not "
        "model the hover part, which depends on the layout only through the minimum-norm split of "
        "the weight (E_hover = (M g)^2 [G^-1]_00, smallest when the module centroid is at the "
        "mass "
        "centre). Whether the total energy follows the fitness therefore depends on how large the "
        "torque part is against the hover part's layout-to-layout spread -- the rows above give "
        "both for each regime. With gains scaled by each structure's M and J_S every "
        "over-actuated "
        "layout gets the same closed-loop poles, so tracking errors differ only through actuator "
        "lags, saturation and noise, not through the fitness. The paper does not state its "
        "controller gains, trajectory amplitudes or sample rate, so its absolute numbers (e.g. "
        "5.84e7 N^2) cannot be compared with these; the comparison is of spreads and orders.",
    ]
    if results.regimes_missing:
        lines += ["", f"Not done here: {results.regimes_missing}."]
    return "\n".join(lines)


def markdown(
    results: StudyResults, paths: FigurePaths, rows: RawRows, rendered_again: bool = False
) -> str:
    """The whole of ``docs/results.md`` (``paths``: each figure relative to the document;
    ``rows``: the raw data read back, :func:`.raw_data.read_flights`; ``rendered_again``: the
    document and figures were written again from the run's saved results).
    """
    header = _header(results)
    if rendered_again:
        header += (
            "\n- The document, its figures and the raw-data files were written again from this "
            "run's saved results (`results/study.pickle`, `reproduce --render`) by the report "
            "code of a later commit; no flight or plan was re-run."
        )
    parts = [
        header,
        _summary(results, rows),
        _definitions(results),
        _fig3(results, paths),
        _fig5(results, paths),
        _structures_section(results, paths),
        "## Table I and Fig. 6: the structures flown, by regime",
        "",
        (f"![fitness vs flight]({paths['scatter']})" if "scatter" in paths else ""),
    ]
    parts += [_regime_section(results, result, paths) for result in results.regimes]
    parts += [_takeoff_criteria(results)]
    parts += [_replication(results, rows), _fault_tolerance(results)]
    parts += [_objectives(results), _fig7(results, paths), _honest(results)]
    return "\n\n".join(parts) + "\n"


# ----------------------------------------------------------------- summary and uncertainty

#: (raw-data column, name in the tables) of the metrics the summary and replication give.
SUMMARY_METRICS = (
    ("energy_integral", "E"),
    ("attitude_rms", "att RMS"),
    ("position_rms", "pos RMS"),
)


@dataclass(frozen=True)
class StructureSet:
    """A set of sampled structures the correlations are computed over."""

    name: str
    labels: tuple[str, ...]
    fitness: tuple[float, ...]


def _normalised_cells(cells_json: str) -> list[list[int]]:
    """Cells of a structures.csv row shifted to start at (0, 0) (rows in module order)."""
    cells = np.asarray(json.loads(cells_json), dtype=np.int64)
    return (cells - cells.min(axis=0)).tolist()


def structure_sets(structure_rows: Sequence[Mapping[str, Any]]) -> list[StructureSet]:
    """Pooled (every distinct sampled layout), pooled in the paper's span, then per GA seed
    (all / span).
    """
    sampled = [r for r in structure_rows if r["sampled"]]
    seeds = sorted({r["ga_seed"] for r in sampled if r["ga_seed"] is not None})
    # The pooled sets hold an exactly repeated layout once: two GA seeds that sample the same
    # cells and module order fly identical flights, and counting both would be
    # pseudo-replication (mirror images fly differently and stay).
    seen: set[tuple[str, str]] = set()
    distinct = []
    for r in sampled:
        key = (r["module_ids"], json.dumps(_normalised_cells(r["cells"])))
        if key not in seen:
            seen.add(key)
            distinct.append(r)

    def make(name: str, rows: Sequence[Mapping[str, Any]]) -> StructureSet:
        return StructureSet(
            name, tuple(r["structure"] for r in rows), tuple(float(r["fitness"]) for r in rows)
        )

    sets = [
        make(f"pooled, {len(seeds)} GA seeds", distinct),
        make("pooled, paper span", [r for r in distinct if r["in_paper_span"]]),
    ]
    if len(seeds) > 1:
        for seed in seeds:
            # a seed's own sample: its GA1 generations and its default (random layouts of the
            # first seed stay in the pooled sets only)
            mine = [r for r in sampled if r["ga_seed"] == seed]
            sets.append(make(f"GA seed {seed}", mine))
            sets.append(
                make(f"GA seed {seed}, paper span", [r for r in mine if r["in_paper_span"]])
            )
    return sets


def _correlations(
    rows: RawRows, regimes: Sequence[str]
) -> dict[tuple[str, str, str], tuple[Correlation, npt.NDArray[np.float64]]]:
    """(regime, set name, column) -> (correlation, per-structure medians of the structures
    that did not fail) from the raw rows.
    """
    flights, structure_rows = rows
    out = {}
    for regime in regimes:
        for group in structure_sets(structure_rows):
            for column, _ in SUMMARY_METRICS:
                metric, bad = regime_matrix(flights, regime, group.labels, column)
                key = f"{regime} {group.name} {column}"
                out[(regime, group.name, column)] = (
                    correlate(group.fitness, metric, bad, key),
                    np.median(metric[~bad], axis=1),
                )
    return out


def _paper_summary_row() -> list[str]:
    energy = [row[2] for row in PAPER_TABLE1]
    attitude = [row[4] for row in PAPER_TABLE1]
    fitness = [row[1] for row in PAPER_TABLE1]
    rng = np.random.default_rng(0)  # unused: n = 4 is exact
    e_test = spearman_permutation_test(fitness, energy, rng)
    a_test = spearman_permutation_test(fitness, attitude, rng)
    return [
        "**paper** (Case 1, Table I)",
        "G(10)..G(80)",
        f"{len(PAPER_TABLE1)} (none stated)",
        f"{_percent_spread(energy):.2f} %",
        f"{_g(e_test.statistic, 3)}, p = {e_test.p_value:.2g} (exact; no interval at n = 4)",
        "—",
        f"{max(attitude) / min(attitude):.2f}",
        f"{_g(a_test.statistic, 3)}, p = {a_test.p_value:.2g} (exact)",
        "—",
        "not stated",
    ]


def _verdict(c: Correlation) -> str:
    """Text like "negative" (interval below 0), "positive", "not significant" or "not resolved"."""
    if not c.resolution.resolved:
        return "not resolved"
    if c.interval.high < 0:
        return "negative"
    if c.interval.low > 0:
        return "positive"
    return "not significant"


def _summary(results: StudyResults, rows: RawRows) -> str:
    flights, _ = rows
    keys = [r.regime.key for r in results.regimes]
    correlations = _correlations(rows, keys)
    sets = structure_sets(rows[1])
    pooled, span = sets[0], sets[1]
    table = [_paper_summary_row()]
    for regime in keys:
        mine = [f for f in flights if f["regime"] == regime]
        failed_count = sum(f["outcome"] != "ok" for f in mine)
        for group in (pooled, span):
            energy, e_med = correlations[(regime, group.name, "energy_integral")]
            attitude, a_med = correlations[(regime, group.name, "attitude_rms")]
            table.append(
                [
                    regime,
                    group.name,
                    f"{energy.structures} ({energy.failed} failed)",
                    f"{_percent_spread(e_med):.3f} %" if e_med.size else "—",
                    correlation_text(energy),
                    without_failed_text(energy),
                    f"{a_med.max() / a_med.min():.3f}" if a_med.size else "—",
                    correlation_text(attitude),
                    without_failed_text(attitude),
                    f"{failed_count}/{len(mine)}",
                ]
            )
    verdicts = {
        (column, group): [
            (regime, _verdict(correlations[(regime, group, column)][0])) for regime in keys
        ]
        for column in ("energy_integral", "attitude_rms")
        for group in (pooled.name, span.name)
    }

    def sentence(column: str, group: str, what: str) -> str:
        found = verdicts[(column, group)]
        parts = []
        for verdict in ("negative", "positive", "not significant", "not resolved"):
            regimes = [r for r, v in found if v == verdict]
            if regimes:
                parts.append(f"{verdict} in {len(regimes)} ({', '.join(regimes)})")
        return f"{what}: " + "; ".join(parts)

    total_failed = sum(f["outcome"] != "ok" for f in flights)
    by_regime = ", ".join(
        f"{k} {sum(f['outcome'] != 'ok' for f in flights if f['regime'] == k)}" for k in keys
    )
    energy_all = sentence(
        "energy_integral",
        pooled.name,
        f"Over all {len(pooled.labels)} sampled structures ({pooled.name}), rho(fitness, E) is",
    )
    attitude_all = sentence("attitude_rms", pooled.name, "For attitude RMS, rho(fitness, att) is")
    energy_span = sentence(
        "energy_integral",
        span.name,
        f"Inside the paper span ({len(span.labels)} structures: G(10)..last + default of each "
        "seed) rho(E) is",
    )
    attitude_span = sentence("attitude_rms", span.name, "rho(att) is")
    conclusions = [
        f"1. {energy_all} of the {len(keys)} regimes (negative: a higher fitness flies with less "
        "energy; only a 95 % bootstrap interval that excludes 0 counts as a sign).",
        f"2. {attitude_all}.",
        f"3. {energy_span}; {attitude_span}; {total_failed} of {len(flights)} flights failed (by "
        f"regime: {by_regime}) and are ranked worst.",
    ]
    return "\n".join(
        [
            "## Summary",
            "",
            "Generated from the raw data (`results/flights.csv`, `results/structures.csv`, "
            "schemas beside them) of this run. Per regime, over every sampled structure and "
            "over those in the paper's span (GA1 G(10)..last + default of each GA seed): the "
            "spread of the median energy E (time integral, failed structures left out), "
            "Spearman rho(fitness, E) with its 95 % bootstrap interval over the structures "
            "(percentile, 9999 resamples) and its two-sided permutation p-value (exact for "
            "n <= 10, otherwise 1e5 seeded permutations with the Monte Carlo standard error), "
            "the same for attitude RMS, and the failed flights (never lifted, touched down, "
            "diverged: `modquad_bringup.evaluation.flight_outcome`). Failed structures are "
            "ranked worst (tied); the correlation without them is beside. A metric whose spread "
            "over the structures is not above its largest seed-to-seed range is printed *not "
            "resolved* instead of a correlation.",
            "",
            _table(
                [
                    "regime",
                    "structures",
                    "n",
                    "E spread",
                    "rho(E) [95 %], p",
                    "rho(E) without failed",
                    "att RMS worst/best",
                    "rho(att) [95 %], p",
                    "rho(att) without failed",
                    "flights failed",
                ],
                table,
            ),
            "",
            "**Conclusions** (generated from the table's verdicts):",
            "",
            *conclusions,
        ]
    )


def _replication(results: StudyResults, rows: RawRows) -> str:
    keys = [r.regime.key for r in results.regimes]
    correlations = _correlations(rows, keys)
    sets = structure_sets(rows[1])
    table = []
    for regime in keys:
        for group in sets:
            cells: list[object] = [regime, group.name]
            first = correlations[(regime, group.name, SUMMARY_METRICS[0][0])][0]
            cells.append(f"{first.structures} ({first.failed} failed)")
            for column, _ in SUMMARY_METRICS:
                c = correlations[(regime, group.name, column)][0]
                cells.append(correlation_text(c))
                cells.append(without_failed_text(c))
            table.append(cells)
    header = ["regime", "structures", "n"]
    for _, name in SUMMARY_METRICS:
        header += [f"rho({name}) [95 %], p", f"rho({name}) without failed"]
    return "\n".join(
        [
            "## Replication across GA runs, with intervals",
            "",
            f"Table I is sampled from GA1 seeds {list(results.plan.table_ga_seeds)} (each "
            "G(1..last) at the generations above + the default optimizer's layout of that "
            "seed). Spearman's rho of fitness with the median metric over the noise seeds, per "
            "GA seed, pooled, and restricted to the paper's span (G(10)..last + default), with "
            "the 95 % bootstrap interval over the structures and the permutation p-value "
            "(rules as in the summary). The pooled sets count an exactly repeated layout (same "
            "cells, same module order) once; mirror images of one layout (the default "
            "optimizer's layouts of the GA seeds share their fitness but are reflections of "
            "each other) fly differently and are kept. A GA seed's own sets hold its GA1 "
            "samples and its "
            "default layout; random layouts (added from the first seed's sample when it does "
            "not span the paper's fitness ratio) are in the pooled sets only. Generated from "
            "`results/flights.csv`.",
            "",
            _table(header, table),
        ]
    )


def _fault_tolerance(results: StudyResults) -> str:
    """Single-module losses: LP hover margins of every structure, and the flown sample."""
    if not results.tolerance:
        return "## Beyond the paper: fault tolerance of the planned layouts\n\nNot run."
    flown = results.flown
    by_regime: dict[str, dict[int, list[study.DeadModuleFlight]]] = {}
    for flight in results.dead_module_flights:
        by_regime.setdefault(flight.regime, {}).setdefault(flight.structure, []).append(flight)
    regimes = sorted(by_regime)
    intact = {r.regime.key: r for r in results.regimes}
    rows = []
    for k, (sampled, tolerance) in enumerate(zip(flown, results.tolerance, strict=True)):
        worst = sampled.structure.modules[tolerance.worst_module].id
        row: list[object] = [
            sampled.label,
            _g(sampled.fitness, 6),
            _g(tolerance.intact_margin, 4),
            f"{100 * tolerance.feasible_fraction:.0f} %",
            f"{_g(tolerance.worst_margin, 4)} ({worst})",
        ]
        for regime in regimes:
            mine = by_regime[regime].get(k, [])
            if not mine:
                row += ["—", "—"]
                continue
            outcomes = [f.figures.outcome for f in mine]
            ok = sum(not failed(o) for o in outcomes)
            killed = ", ".join(sampled.structure.modules[f.module].id for f in mine)
            baseline = intact[regime].figures[k][0].position_rms if regime in intact else math.nan
            worst_rms = max(f.figures.position_rms for f in mine)
            bad = sorted({o for o in outcomes if failed(o)})
            row += [
                f"{ok}/{len(mine)} ok"
                + (f" (**{', '.join(bad)}**)" if bad else "")
                + f"; killed {killed}",
                f"{_g(worst_rms, 3)} / {_g(baseline, 3)}",
            ]
        rows.append(row)
    header = [
        "structure",
        "fitness",
        "intact hover margin (N)",
        "single losses with a level hover",
        "worst remaining margin (N) (module)",
    ]
    for regime in regimes:
        header += [
            f"regime {regime}: dead-module flights",
            f"regime {regime}: worst pos RMS with a dead module / intact (m)",
        ]
    sampled_count = len(results.structures)
    fitness = [s.fitness for s in results.structures]
    worst_margins = [t.worst_margin for t in results.tolerance[:sampled_count]]
    test = spearman_permutation_test(fitness, worst_margins, np.random.default_rng(18))
    return "\n".join(
        [
            "## Beyond the paper: fault tolerance of the planned layouts",
            "",
            "A dead module keeps its mass and cell and gives no thrust. For every flown "
            "structure and every single-module loss, the largest hover margin t of a level "
            "hover is the linear program max t s.t. the remaining thrusts f_j in [0, T_max,j - "
            "t] carry the weight with no torque about the mass centre (exact: a level hover of "
            "coplanar modules needs only vertical thrust; -inf where none exists or the rest is "
            "collinear; `modquad_bringup.evaluation.fault_tolerance`, HiGHS). *Intact hover "
            "margin*: the same LP with every module alive (it is above the minimum-norm margin "
            "of the Table I structures list, which ignores the limits). Flown: the structures "
            f"of GA seed {results.plan.table_ga_seeds[0]} (and the random layouts), each with "
            f"{study.FLOWN_FAULTS_PER_STRUCTURE} modules killed in turn at t = "
            f"{study.FAULT_TIME:g} s -- the worst-case module of the LP and "
            f"{study.FLOWN_FAULTS_PER_STRUCTURE - 1} drawn with seed 18 -- in regimes "
            f"{', '.join(regimes) or 'none'} (noise seed {results.plan.noise_seeds[0]}); "
            "outcome by the failed-flight classifier, position RMS after the take-off window "
            "against the same flight without the fault.",
            "",
            f"Spearman(fitness, worst remaining margin) over the {sampled_count} sampled "
            f"structures: {_g(test.statistic, 3)} ({'exact ' if test.exact else ''}p = "
            f"{test.p_value:.2g}).",
            "",
            _table(header, rows),
        ]
    )
