"""The studies of the paper's evaluation as functions of seeds and sizes, returning frozen
dataclasses (what :mod:`.report` and :mod:`.figures` read; :mod:`.handoff` bundles them).

* :func:`five_module_layouts` -- Fig. 3: every layout of five equal modules ranked by fitness.
* :func:`convergence` -- Fig. 5: GA1 / GA2 best fitness per generation over seeds, the default
  optimizer's best fitness against wall time, the GA1 layouts at chosen generations.
* :func:`sample_structures` -- Table I: layouts sampled along a GA1 run on case1 plus the default
  optimizer's, layouts planned with lambda3 > 0 and, where the run does not span the paper's
  fitness range, random valid layouts.
* :data:`REGIMES`, :func:`fly_regime` -- Table I / Fig. 6: each structure flown in each regime
  with the same (paired) noise seeds.
* :func:`optimality` -- Fig. 7: planning time and gap to the exhaustive optimum by n, and the
  large-n times.

The regimes, the reference trajectories, the take-off window, the lambda3 values and the
structure sampling are fixed here, before any result is generated, and printed verbatim into
``docs/results.md``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
import math
import time
from typing import Any

import numpy as np
import numpy.typing as npt

from modquad_bringup.runner import run, RunConfig
from modquad_common.inventory import load_inventory, Module
from modquad_common.module_model import random_inventory
from modquad_common.structure import FlightStructure, random_layout
from modquad_ctrl.controller import Gains
from modquad_ctrl.trajectories import SixDof
from modquad_opt.model.fitness import evaluate_cells, FitnessModel, hover_margins_cells
from modquad_opt.model.polyomino import orbit_representatives
from modquad_opt.planner import plan, PlannerSettings, PlanResult
from modquad_opt.search.optimizer import Progress

from .flight_metrics import flight_figures, flight_traces, FlightFigures, FlightTraces
from .scheduling import chunk_for, parallel_map, Workers

IntArray = npt.NDArray[np.int64]

#: The paper's fitness spread in Table I: G(10) -1332.9 over G(80) -987.8.
PAPER_FITNESS_RATIO = 1332.9 / 987.8
#: Generations of GA1 sampled for Table I (plus the last one), the paper's G(10..80) extended
#: to earlier generations because modquad's GA1 converges by about generation 20.
TABLE_GENERATIONS = (1, 3, 5, 10, 20, 40)
#: lambda3 values (1/N^2) of the extra planned layouts (item 6). On case1 the hover energy
#: E_hover is about 3.27e4 N^2 (32 660-33 143 N^2 over the Table I structures of GA seed 1 in the
#: run of 2026-12-24) and varies by tens of N^2 between good layouts, the paper's terms by a
#: few units to tens: 0.1 lets the term matter, 1.0 lets it dominate.
LAMBDA3_VALUES = (0.1, 1.0)
#: Random valid layouts are added at these multiples of the best sampled fitness when the GA
#: run and the default layout do not span PAPER_FITNESS_RATIO; they must hover with this
#: margin (N) so that regimes a-c compare tracking, not saturation.
RANDOM_TARGET_RATIOS = (1.6, 2.2)
RANDOM_MIN_MARGIN = 5.0
#: The paper's Table I starts at G(10): the span the correlations are also given for.
PAPER_SPAN_FIRST_GENERATION = 10
#: Take-off transient: flights start level at rest on the ground 1 m below the reference's
#: first point; samples before this time (s) are left out of the windowed figures.
TAKEOFF = 5.0


# ------------------------------------------------------------------------------------ Fig. 3


@dataclass(frozen=True, eq=False)
class RankedLayout:
    """A layout (cells (n, 2)) with its fitness terms."""

    cells: IntArray
    fitness: float
    condition: float
    sigma_min: float


def five_module_layouts(modules: Sequence[Module]) -> list[RankedLayout]:
    """Every layout shape of the five (equal, xy-isotropic) ``modules``, one per rotation /
    reflection class (the 12 free pentominoes: such moves keep the fitness of equal modules),
    best first. The chain is under-actuated: fitness -inf.
    """
    if len(modules) != 5:
        raise ValueError(f"five modules expected, got {len(modules)}")
    shapes, _ = orbit_representatives(5, 8)
    model = FitnessModel.from_modules(modules)
    batch = evaluate_cells(shapes, model)
    order = np.argsort(-batch.fitness, kind="stable")
    return [
        RankedLayout(
            np.asarray(shapes[k]),
            float(batch.fitness[k]),
            float(batch.condition[k]),
            float(batch.sigma_min[k]),
        )
        for k in order
    ]


# ------------------------------------------------------------------------------------ Fig. 5


@dataclass(frozen=True, eq=False)
class ConvergenceRun:
    """One planner run: best fitness per generation (entry 0 = initial population), its wall
    time (s), and for the default optimizer its best fitness against elapsed time (s).
    """

    method: str
    seed: int
    history: tuple[float, ...]
    wall_time: float
    generations: int
    result: PlanResult
    timeline: tuple[tuple[float, float], ...] = ()


#: The methods Fig. 5 compares, in the order of its table.
CONVERGENCE_METHODS = ("ga1", "ga2", "default")


@dataclass(frozen=True, eq=False)
class ConvergenceCase:
    """Fig. 5 on one inventory: ``runs[method]`` for each of :data:`CONVERGENCE_METHODS`, one
    run per seed in seed order.
    """

    inventory: str
    runs: Mapping[str, tuple[ConvergenceRun, ...]]

    @property
    def n(self) -> int:
        """Modules in the inventory."""
        return self.runs["ga1"][0].result.structure.n


def convergence(
    inventory: str, modules: Sequence[Module], seeds: Sequence[int]
) -> ConvergenceCase:
    """GA1, GA2 and the default optimizer on ``modules`` (the inventory named ``inventory``),
    one run per seed. The default runs with the hover constraint off (GA1 / GA2 have none), so
    the three optimise one objective.
    """
    runs: dict[str, list[ConvergenceRun]] = {method: [] for method in CONVERGENCE_METHODS}
    for method in CONVERGENCE_METHODS:
        for seed in seeds:
            timeline: list[tuple[float, float]] = []

            def record(progress: Progress, timeline: list[tuple[float, float]] = timeline) -> None:
                timeline.append((float(progress.elapsed), float(progress.best_fitness)))

            settings = PlannerSettings(method=method, seed=int(seed), hover_constraint=False)
            result = plan(modules, settings, progress=record if method == "default" else None)
            runs[method].append(
                ConvergenceRun(
                    method,
                    int(seed),
                    result.best_fitness_history,
                    result.wall_time,
                    result.generations,
                    result,
                    tuple(timeline) + ((result.wall_time, result.fitness),),
                )
            )
    return ConvergenceCase(inventory, {method: tuple(group) for method, group in runs.items()})


def padded_histories(runs: Sequence[ConvergenceRun]) -> npt.NDArray[np.float64]:
    """(R, G) best fitness per generation of runs of different lengths; a run that stopped
    (converged) keeps its last value.
    """
    length = max(len(r.history) for r in runs)
    out = np.empty((len(runs), length))
    for k, r in enumerate(runs):
        out[k, : len(r.history)] = r.history
        out[k, len(r.history) :] = r.history[-1]
    return out


# ------------------------------------------------------------------------------------ Table I


@dataclass(frozen=True, eq=False)
class SampledStructure:
    """A structure of Table I with where it came from: ``ga_seed`` the GA1 / default seed of its
    sample (None: a random layout), ``generation`` its GA1 generation (None: not from GA1).
    """

    label: str
    source: str
    structure: FlightStructure
    fitness: float
    ga_seed: int | None = None
    generation: int | None = None

    @property
    def in_paper_span(self) -> bool:
        """From the paper's span of Table I: GA1 at generation >= 10 (up to its last), or the
        default optimizer's layout of the same seed (planned with lambda3 = 0).
        """
        if self.generation is not None:
            return self.generation >= PAPER_SPAN_FIRST_GENERATION
        return self.source == f"default seed {self.ga_seed}"


def _fitness_of(structure: FlightStructure) -> float:
    model = FitnessModel.from_modules(structure.modules, structure.module_size)
    return float(evaluate_cells(structure.cells, model).fitness[0])


def sample_structures(
    modules: Sequence[Module],
    ga_seed: int,
    layout_seed: int,
    generations: Sequence[int] = TABLE_GENERATIONS,
    lambda3_values: Sequence[float] = LAMBDA3_VALUES,
    add_random: bool = True,
    label_prefix: str = "",
) -> tuple[list[SampledStructure], list[SampledStructure]]:
    """Table I structures: GA1 (seed ``ga_seed``) at ``generations`` and its last, the default
    optimizer's layout (hover constraint on, as shipped) and, if ``add_random`` and these do
    not span :data:`PAPER_FITNESS_RATIO`, random valid layouts (``layout_seed``) at
    :data:`RANDOM_TARGET_RATIOS` times the best. Returns (paper-fitness structures, layouts
    planned with each lambda3 in ``lambda3_values`` by the default optimizer); every label
    starts with ``label_prefix``.
    """
    ga = plan(modules, PlannerSettings(method="ga1", seed=int(ga_seed)))
    last = len(ga.best_cells_history) - 1
    picks = [g for g in generations if g < last and np.isfinite(ga.best_fitness_history[g])] + [
        last
    ]
    out: list[SampledStructure] = []
    seen: set[bytes] = set()
    for g in picks:
        cells = np.asarray(ga.best_cells_history[g])
        key = (cells - cells.min(axis=0)).tobytes()
        if key in seen:  # GA1 repeats its best once converged: skip duplicates
            continue
        seen.add(key)
        structure = FlightStructure(tuple(modules), cells, ga.structure.module_size)
        out.append(
            SampledStructure(
                f"{label_prefix}G({g})" + (" last" if g == last else ""),
                f"GA1 seed {ga_seed}",
                structure,
                _fitness_of(structure),
                int(ga_seed),
                int(g),
            )
        )
    default = plan(modules, PlannerSettings(method="default", seed=int(ga_seed)))
    out.append(
        SampledStructure(
            f"{label_prefix}default",
            f"default seed {ga_seed}",
            default.structure,
            _fitness_of(default.structure),
            int(ga_seed),
        )
    )
    best = max(s.fitness for s in out)
    worst = min(s.fitness for s in out)
    if add_random and worst / best < PAPER_FITNESS_RATIO:
        rng = np.random.default_rng(layout_seed)
        model = FitnessModel.from_modules(modules)
        n = len(modules)
        pool = np.stack([random_layout(n, rng)[rng.permutation(n)] for _ in range(4000)])
        fitness = evaluate_cells(pool, model).fitness
        margin = hover_margins_cells(pool, model)
        usable = np.isfinite(fitness) & (margin >= RANDOM_MIN_MARGIN)
        for ratio in RANDOM_TARGET_RATIOS:
            target = ratio * best
            candidates = np.flatnonzero(usable)
            k = candidates[np.argmin(np.abs(fitness[candidates] - target))]
            usable[k] = False
            structure = FlightStructure(tuple(modules), pool[k], model.module_size)
            out.append(
                SampledStructure(
                    f"{label_prefix}random {ratio:g}x",
                    f"random layout seed {layout_seed}",
                    structure,
                    _fitness_of(structure),
                )
            )
    out.sort(key=lambda s: s.fitness)
    planned = []
    for lambda3 in lambda3_values:
        result = plan(
            modules, PlannerSettings(method="default", seed=int(ga_seed), lambda3=float(lambda3))
        )
        planned.append(
            SampledStructure(
                f"{label_prefix}default l3={lambda3:g}",
                f"default seed {ga_seed}, lambda3 {lambda3:g}",
                result.structure,
                _fitness_of(result.structure),
                int(ga_seed),
            )
        )
    return out, planned


def replicated_structures(
    modules: Sequence[Module], ga_seeds: Sequence[int], layout_seed: int
) -> tuple[list[SampledStructure], list[SampledStructure]]:
    """Table I sampled from several GA runs (issue 18): :func:`sample_structures` for each seed
    of ``ga_seeds`` (labels "s<seed> ..." when there are several); the random layouts (if the
    first run needs them) and the lambda3 layouts come from the first seed only. Returns (all
    sampled structures in fitness order, worst first; the lambda3 layouts).
    """
    if not ga_seeds:
        raise ValueError("at least one GA seed is needed")
    several = len(ga_seeds) > 1
    structures: list[SampledStructure] = []
    planned: list[SampledStructure] = []
    for k, seed in enumerate(ga_seeds):
        sampled, lambda3_layouts = sample_structures(
            modules,
            int(seed),
            layout_seed,
            lambda3_values=LAMBDA3_VALUES if k == 0 else (),
            add_random=k == 0,
            label_prefix=f"s{seed} " if several else "",
        )
        structures += sampled
        planned += lambda3_layouts
    structures.sort(key=lambda s: s.fitness)
    return structures, planned


@dataclass(frozen=True)
class Regime:
    """A flight regime of Table I (fixed before the results; see ``docs/results.md``).

    Attributes
    ----------
    key : "a", "b", ...
    title : one line.
    description : what it tests and why.
    trajectory : SixDof reference.
    gain_options : keyword arguments of :class:`Gains` beyond the default frequencies (the
        control issue's gain_mode, nominal_mass, nominal_inertia, feedforward_model).
    run_options : keyword arguments of :class:`RunConfig` (the control issue's allocation).
    max_thrust_factor : max thrusts are multiplied by this (regime d).
    """

    key: str
    title: str
    description: str
    trajectory: SixDof
    gain_options: tuple[tuple[str, object], ...] = ()
    run_options: tuple[tuple[str, object], ...] = ()
    max_thrust_factor: float = 1.0


GENTLE = SixDof(center=(0.0, 0.0, 1.0))
#: >= 20 degrees roll / pitch at 2-3 s periods (issue 10, regime b), 40 degrees yaw at 3 s.
AGGRESSIVE = SixDof(
    center=(0.0, 0.0, 1.0),
    roll_amplitude=math.radians(20.0),
    pitch_amplitude=math.radians(20.0),
    yaw_amplitude=math.radians(40.0),
    roll_period=2.0,
    pitch_period=2.5,
    yaw_period=3.0,
)

REGIMES: tuple[Regime, ...] = (
    Regime(
        "a",
        "min_norm allocation, gains scaled by each structure, gentle reference",
        "The README's former Table I: SixDof with roll/pitch/yaw 5/5/10 deg at 4/5/6 s periods, "
        "figure-eight of 12 s; gains scaled by M and J_S (every structure gets the same poles); "
        "minimum-norm allocation, thrust clipped by the actuators only.",
        GENTLE,
    ),
    Regime(
        "b",
        "aggressive reference, gains scaled",
        "As a, with roll/pitch/yaw 20/20/40 deg at 2/2.5/3 s periods: angular accelerations of "
        "about 3-4 rad/s^2, where the torque part of the thrust (what the fitness models) is no "
        "longer negligible.",
        AGGRESSIVE,
    ),
)


def available_regimes() -> tuple[tuple[Regime, ...], str | None]:
    """The regimes this code base can fly, and why the others are left out (None if none is).

    Regimes c and d need the settings of the control issue: ``gain_mode``, ``nominal_mass``,
    ``nominal_inertia``, ``feedforward_model`` of :class:`Gains` and ``allocation`` of
    :class:`RunConfig`.
    """
    names = set(Gains.__dataclass_fields__) | set(RunConfig.__dataclass_fields__)
    needed = {"gain_mode", "nominal_mass", "nominal_inertia", "feedforward_model", "allocation"}
    if needed <= names:
        # a and b are defined on min_norm allocation and scaled gains (not the new defaults).
        pinned = [
            replace(
                r,
                gain_options=(("gain_mode", "scaled"),) + r.gain_options,
                run_options=(("allocation", "min_norm"),) + r.run_options,
            )
            for r in REGIMES
        ]
        return tuple(pinned) + control_regimes(load_inventory("case1")), None
    return REGIMES, (
        "regimes c (fixed gains from a nominal inertia, feed-forward true vs none) and d (lowered "
        "max thrusts, min_norm with clipping vs thrust_limited) need the controller settings "
        f"{', '.join(sorted(needed))} of the control issue (issue 9), which the closed-loop "
        f"runner of this build does not have (missing: {', '.join(sorted(needed - names))})"
    )


#: Regime d: every module's max thrust is multiplied by this (60 N -> 42 N), so that the
#: structures with the largest hover thrusts (about 36 N on case1) saturate on the aggressive
#: reference.
LOWERED_THRUST_FACTOR = 0.7


def nominal_structure(modules: Sequence[Module]) -> FlightStructure:
    """The nominal structure of regime c: the modules in inventory order row by row in a
    near-square rectangle -- a layout none of the compared structures has.
    """
    n = len(modules)
    width = int(math.ceil(math.sqrt(n)))
    cells = np.array([(k % width, k // width) for k in range(n)], dtype=np.int64)
    return FlightStructure(tuple(modules), cells, 0.4)


def control_regimes(modules: Sequence[Module]) -> tuple[Regime, ...]:
    """Regimes c and d (they need the control issue's settings, see :func:`available_regimes`).
    Regime c's fixed gains come from the mass and principal inertia of
    :func:`nominal_structure` of ``modules``.
    """
    nominal = nominal_structure(modules)
    inertia = tuple(float(v) for v in np.diag(nominal.inertia))
    fixed = (
        ("gain_mode", "fixed"),
        ("nominal_mass", float(nominal.total_mass)),
        ("nominal_inertia", inertia),
    )
    min_norm = (("allocation", "min_norm"),)
    scaled = (("gain_mode", "scaled"), ("feedforward_model", "true"))
    return (
        Regime(
            "c1",
            "fixed gains from a nominal inertia, feed-forward on the true model",
            "Aggressive reference of b; the same gains for every structure, computed from the "
            "mass "
            f"and principal inertia {tuple(round(v, 2) for v in inertia)} kg m^2 of a nominal "
            "layout (the modules row by row in a rectangle, not one of the compared structures); "
            "the feed-forward terms use each structure's true M and J_S.",
            AGGRESSIVE,
            gain_options=fixed + (("feedforward_model", "true"),),
            run_options=min_norm,
        ),
        Regime(
            "c2",
            "fixed gains from a nominal inertia, no feed-forward",
            "As c1 without the model feed-forward (feedforward_model none: the translational "
            "reference-acceleration, the gyroscopic and the reference angular-acceleration terms "
            "are all off; the weight is still compensated with the true mass): the structure's "
            "own mass and inertia then act on the tracking error directly.",
            AGGRESSIVE,
            gain_options=fixed + (("feedforward_model", "none"),),
            run_options=min_norm,
        ),
        Regime(
            "d1",
            "max thrusts lowered, min_norm allocation with clipping",
            f"Aggressive reference of b, gains scaled; every module's max thrust x "
            f"{LOWERED_THRUST_FACTOR:g} (60 -> {60 * LOWERED_THRUST_FACTOR:g} N); minimum-norm "
            "allocation, thrusts clipped at the actuators.",
            AGGRESSIVE,
            gain_options=scaled,
            run_options=min_norm,
            max_thrust_factor=LOWERED_THRUST_FACTOR,
        ),
        Regime(
            "d2",
            "max thrusts lowered, thrust_limited allocation",
            "As d1 with the thrust-limited allocation of the control issue (the wrench is "
            "allocated within each module's max thrust).",
            AGGRESSIVE,
            gain_options=scaled,
            run_options=(("allocation", "thrust_limited"),),
            max_thrust_factor=LOWERED_THRUST_FACTOR,
        ),
    )


def with_max_thrust_factor(structure: FlightStructure, factor: float) -> FlightStructure:
    """The same layout with every module's max thrust scaled by ``factor``."""
    if factor == 1.0:
        return structure
    modules = tuple(
        Module(m.id, m.mass, m.inertia, m.max_thrust * factor) for m in structure.modules
    )
    return FlightStructure(modules, structure.cells, structure.module_size)


@dataclass(frozen=True, eq=False)
class RegimeResult:
    """figures[s][k]: structure s (in the order given) flown with noise seed seeds[k]."""

    regime: Regime
    seeds: tuple[int, ...]
    figures: list[list[FlightFigures]]
    traces: dict[int, FlightTraces]
    wall_time: float


@dataclass(frozen=True, eq=False)
class FlightTask:
    """One flight of a regime: ``structure`` flown along ``trajectory`` with noise seed
    ``seed``; ``keep_traces`` keeps its Fig. 6 time series.
    """

    structure: FlightStructure
    trajectory: SixDof
    config: RunConfig
    seed: int
    keep_traces: bool


def _fly_one(task: FlightTask) -> tuple[FlightFigures, FlightTraces | None]:
    """One flight (a top-level function so a process pool can run it)."""
    result = run(task.structure, task.trajectory, task.config, np.random.default_rng(task.seed))
    traces = flight_traces(result, task.structure, TAKEOFF) if task.keep_traces else None
    return flight_figures(result, task.structure, TAKEOFF), traces


def fly_regime(
    regime: Regime,
    structures: Sequence[FlightStructure],
    seeds: Sequence[int],
    duration: float,
    trace_indices: Sequence[int] = (),
    jobs: Workers = 1,
) -> RegimeResult:
    """Fly every structure with every noise seed (paired: seed k is the same for all) in the
    ROS-free closed loop, from the ground, for ``duration`` s; keep the Fig. 6 traces of the
    structures in ``trace_indices`` for the first seed. ``jobs`` > 1 flies in that many
    processes (every flight is deterministic for its seed, so the results do not change).
    """
    gain_options: dict[str, Any] = dict(regime.gain_options)
    run_options: dict[str, Any] = dict(regime.run_options)
    gains = Gains(**gain_options)
    config = RunConfig(duration=duration, start="ground", gains=gains, **run_options)
    start = time.perf_counter()
    tasks = [
        FlightTask(
            with_max_thrust_factor(structure, regime.max_thrust_factor),
            regime.trajectory,
            config,
            int(seed),
            k == 0 and s in trace_indices,
        )
        for s, structure in enumerate(structures)
        for k, seed in enumerate(seeds)
    ]
    flown = parallel_map(_fly_one, tasks, jobs, chunksize=chunk_for(len(tasks), jobs))
    figures: list[list[FlightFigures]] = []
    traces: dict[int, FlightTraces] = {}
    for s in range(len(structures)):
        row = flown[s * len(seeds) : (s + 1) * len(seeds)]
        figures.append([f for f, _ in row])
        if row[0][1] is not None:
            traces[s] = row[0][1]
    return RegimeResult(
        regime, tuple(int(s) for s in seeds), figures, traces, time.perf_counter() - start
    )


# ------------------------------------------------------------------------------------ Fig. 7


@dataclass(frozen=True)
class OptimalityRow:
    """One (inventory, seed) pair at size n: wall time (s) and relative gap to the exhaustive
    optimum (optimum - fitness) / |optimum| of each method.
    """

    n: int
    inventory_seed: int
    seed: int
    times: dict[str, float]
    gaps: dict[str, float]


@dataclass(frozen=True)
class LargeRow:
    """Time (s) and fitness of each method at a large n (one inventory)."""

    n: int
    inventory: str
    times: dict[str, list[float]]
    fitness: dict[str, list[float]]


HEURISTICS = ("ga1", "ga2", "default")


def _optimality_inventory(task: tuple[int, int, int]) -> tuple[float, list[OptimalityRow]]:
    """One inventory of Fig. 7: its exhaustive optimum and every (method, seed) run on it."""
    n, inventory_seed, seeds = task
    modules = random_inventory(n, np.random.default_rng(inventory_seed), module_size=0.4)
    optimum = plan(modules, PlannerSettings(method="exhaustive", seed=0, hover_constraint=False))
    if optimum.stopped_by != "complete":
        raise RuntimeError(f"exhaustive n = {n} did not complete ({optimum.stopped_by})")
    rows = []
    for seed in range(seeds):
        times, gaps = {"exhaustive": optimum.wall_time}, {}
        for method in HEURISTICS:
            settings = PlannerSettings(method=method, seed=seed, hover_constraint=False)
            result = plan(modules, settings)
            times[method] = result.wall_time
            gaps[method] = (optimum.fitness - result.fitness) / abs(optimum.fitness)
        rows.append(OptimalityRow(n, inventory_seed, seed, times, gaps))
    return optimum.wall_time, rows


def optimality(
    sizes: Sequence[int],
    inventories: Callable[[int], int],
    seeds_per_inventory: Callable[[int], int],
    jobs: Workers = 1,
) -> tuple[list[OptimalityRow], dict[int, list[float]]]:
    """Per n: ``inventories(n)`` heterogeneous inventories (masses U(1, 5.5) kg, inventory seed
    1000 n + i), one exhaustive run each (hover constraint off, like the GA), and GA1, GA2 and
    the default optimizer with seeds 0 .. ``seeds_per_inventory(n)`` - 1, one inventory per
    process when ``jobs`` > 1 (every planner is single-threaded). Returns the rows and the
    exhaustive wall times per n.
    """
    # Largest n first, so the longest exhaustive runs do not end up alone at the end of a pool.
    tasks = [
        (n, 1000 * n + i, seeds_per_inventory(n))
        for n in sorted(sizes, reverse=True)
        for i in range(inventories(n))
    ]
    rows: list[OptimalityRow] = []
    exhaustive_times: dict[int, list[float]] = {n: [] for n in sizes}
    for (n, _, _), (exhaustive_time, inventory_rows) in zip(
        tasks, parallel_map(_optimality_inventory, tasks, jobs), strict=True
    ):
        exhaustive_times[n].append(exhaustive_time)
        rows.extend(inventory_rows)
    return rows, exhaustive_times


def _large_run(task: tuple[Sequence[Module], str, int]) -> tuple[float, float]:
    modules, method, seed = task
    result = plan(modules, PlannerSettings(method=method, seed=int(seed), hover_constraint=False))
    return result.wall_time, result.fitness


def large_n(
    entries: Sequence[tuple[int, str]], seeds: Sequence[int], jobs: Workers = 1
) -> list[LargeRow]:
    """GA1, GA2 and the default optimizer (hover constraint off) at large n: ``entries`` are
    (n, inventory) with inventory a shipped name or "random:SEED" (masses U(1, 5.5) kg).
    """
    out = []
    for n, name in entries:
        if name.startswith("random:"):
            modules = random_inventory(
                n, np.random.default_rng(int(name.split(":")[1])), module_size=0.4
            )
        else:
            modules = load_inventory(name)
        if len(modules) != n:
            raise ValueError(f"inventory {name} has {len(modules)} modules, not {n}")
        tasks = [(modules, method, seed) for method in HEURISTICS for seed in seeds]
        runs = iter(parallel_map(_large_run, tasks, jobs))
        times: dict[str, list[float]] = {m: [] for m in HEURISTICS}
        fitness: dict[str, list[float]] = {m: [] for m in HEURISTICS}
        for method in HEURISTICS:
            for _ in seeds:
                wall_time, value = next(runs)
                times[method].append(wall_time)
                fitness[method].append(value)
        out.append(LargeRow(n, name, times, fitness))
    return out


# ------------------------------------------------------------------------ fault tolerance

#: s: when the module dies in the flown single-loss cases (2 s after the take-off window, so
#: that the quick run's 10 s flights fly 3 s on the remaining modules).
FAULT_TIME = 7.0
#: Modules killed per structure in flight: the worst case and seeded others.
FLOWN_FAULTS_PER_STRUCTURE = 3
#: Regimes the single losses are flown in (the gentle and the aggressive reference).
FAULT_REGIMES = ("a", "b")


@dataclass(frozen=True, eq=False)
class DeadModuleFlight:
    """One flight of ``structure`` (an index of the flown list) with module ``module`` (index)
    dead from :data:`FAULT_TIME` on, in regime ``regime`` with noise seed ``seed``.
    """

    regime: str
    structure: int
    module: int
    seed: int
    figures: FlightFigures


def fly_dead_modules(
    regime: Regime,
    structures: Sequence[FlightStructure],
    modules: Sequence[Sequence[int]],
    seed: int,
    duration: float,
    jobs: Workers = 1,
) -> list[DeadModuleFlight]:
    """Fly structure s with module modules[s][j] dead at :data:`FAULT_TIME` (each a flight) in
    ``regime`` (its gains, allocation and max-thrust factor), noise seed ``seed``.
    """
    from modquad_sim.faults import ModuleFault

    if duration <= FAULT_TIME:
        raise ValueError(f"flights of {duration} s end before the fault at {FAULT_TIME} s")
    gain_options: dict[str, Any] = dict(regime.gain_options)
    run_options: dict[str, Any] = dict(regime.run_options)
    gains = Gains(**gain_options)
    pairs = [(s, int(m)) for s in range(len(structures)) for m in modules[s]]
    tasks = []
    for s, m in pairs:
        structure = with_max_thrust_factor(structures[s], regime.max_thrust_factor)
        config = RunConfig(
            duration=duration,
            start="ground",
            gains=gains,
            faults=(ModuleFault(structure.modules[m].id, FAULT_TIME, "dead"),),
            **run_options,
        )
        tasks.append(FlightTask(structure, regime.trajectory, config, int(seed), False))
    flown = parallel_map(_fly_one, tasks, jobs)
    return [
        DeadModuleFlight(regime.key, s, m, int(seed), figures)
        for (s, m), (figures, _) in zip(pairs, flown, strict=True)
    ]
