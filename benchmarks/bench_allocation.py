"""Allocation benchmark: thrust-limited solvers side by side on the controller's own problem.

    source ros2_ws/env.sh && python benchmarks/bench_allocation.py [--cycles 200] [--runs 5]
        [--sections solvers unconstrained unreachable period] [--sizes 5 30 100]
        [--baseline DIR]

Problem (what ``allocation: thrust_limited`` solves every control period):
min sum |F_i|^2 s.t. W F = u, |F_i| <= T_i. For n = 5, 30, 100 a random over-actuated layout
(modquad_common.structure.random_layout, random inventory, seed 0) flies a smooth sequence of
wrenches u_k (hover plus a slow 6-DoF sinusoid, ``--cycles`` of them, 100 Hz); the limits are set
to the modules' max thrusts scaled to 2 % above the tightest level at which every u_k stays
reachable, so limits bind in most cycles (the last column says in how many). Solvers:

* ``min_norm``: F = pinv(W) u (today's; the fast path of the others);
* ``dual_newton``: modquad_ctrl.dual_solver (exact, warm-started from the previous cycle);
* ``dual_newton_cold``: the same without warm start;
* ``fast_path``: dual_newton with limits 100 times higher (none binds): pinv(W) u and the limit
  check, what an unconstrained cycle costs with ``thrust_limited``;
* ``clarabel``: the SOCP (one second-order cone per module), a new solver per cycle (an interior
  point method has no warm start);
* ``osqp`` / ``daqp`` / ``proxsuite``: the QP form with a polyhedral inner approximation of each
  ball: ``_box``, |F_ij| <= T_i / sqrt(3) (the largest axis-aligned box in the ball), and
  ``_hull``, the convex hull of 32 points on the sphere (60 facets per module); osqp warm-started
  (proxsuite's warm start crashes on this problem, see make_proxsuite).

Printed per solver and n: median cycle time (ms; median over the cycles, then median of
``--runs`` runs), the largest |W F - u| over the solved cycles (exactness), the largest
|F_i| / T_i, the mean relative excess of sum |F_i|^2 over clarabel's at tight tolerances (the
optimality; the polyhedral forms pay for their smaller feasible set), and the cycles a solver
could not solve (infeasible: the box cuts the vertical thrust to 58 %, the hull to its inner
radius). Then the cost of a whole unconstrained allocation call of the controller
(``MinNormAllocator.forces`` vs the fault-tolerant allocator in both modes), and the lexicographic
path of demands out of reach (modquad_ctrl.priority: vertical force doubled, lateral force x 8,
torque x 4, both priority orders, 20 cycles through the controller's allocator so the stages
are warm-started as in flight) with the worst kept fraction of any level over clarabel's
per-level maximum (test helper ``level_reference``).

Section ``period`` is the controller's whole allocation call per control period,
``FaultTolerantAllocator.allocate`` (the API the trees since issue 14 share), on the same 200-cycle
sequence in three regimes -- no limit binding (limits x 100: the fast path), limits binding
(the sequence above), out of reach (vertical force doubled) -- with the median and the 99th
percentile of the wall time and of the thread CPU time per call. ``--baseline DIR`` (a checkout
of another commit, e.g. ``git worktree add /tmp/before main``) runs that section with DIR's
modquad packages too, alternating the two trees run by run in child processes, so before and
after are measured in one run under the same load. The machine is shared: compare ratios
within one run.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import time
import timeit

import numpy as np
import scipy.sparse as sp

REPO = Path(__file__).resolve().parent.parent
# src/modquad_ctrl/test: the clarabel reference of the max-fraction problem (reference_socp)
for extra in (
    "src/modquad_common",
    "src/modquad_opt",
    "src/modquad_sim",
    "src/modquad_ctrl",
    "src/modquad_ctrl/test",
):
    if str(REPO / extra) not in sys.path:
        sys.path.append(str(REPO / extra))

# only what every tree since issue 14 has at module level: ``--baseline`` runs this file with an
# older tree's packages; the sections that need today's modules import them where they run
from modquad_common.geometry import GRAVITY  # noqa: E402
from modquad_common.module_model import random_inventory  # noqa: E402
from modquad_common.structure import FlightStructure, random_layout  # noqa: E402
from modquad_ctrl.fault_tolerant import FaultTolerantAllocator  # noqa: E402
from modquad_ctrl.thrust_limited import ThrustLimitedAllocator  # noqa: E402


def problem(
    n: int, cycles: int, seed: int = 0
) -> tuple[ThrustLimitedAllocator, np.ndarray, np.ndarray]:
    """(allocator, limits (n,), wrenches (cycles, 6)) of one benchmark case."""
    rng = np.random.default_rng(seed)
    while True:
        structure = FlightStructure(random_inventory(n, rng, 0.4), random_layout(n, rng), 0.4)
        if structure.over_actuated:
            break
    allocator = ThrustLimitedAllocator(structure.positions)
    weight = structure.total_mass * GRAVITY
    t = np.arange(cycles) * 0.01
    span = float(np.ptp(structure.positions[:, :2], axis=0).max()) + 0.4
    wrenches = np.column_stack(
        [
            0.15 * weight * np.sin(0.9 * t),
            0.15 * weight * np.cos(0.7 * t),
            weight * (1.0 + 0.1 * np.sin(1.3 * t)),
            0.05 * weight * span * np.sin(1.1 * t),
            0.05 * weight * span * np.cos(0.8 * t),
            0.02 * weight * span * np.sin(0.6 * t),
        ]
    )
    norms = np.linalg.norm((wrenches @ allocator.pseudo_inverse.T).reshape(cycles, n, 3), axis=2)
    # the modules' max thrusts scaled to the tightest level (2 % steps down from where min-norm
    # just fits) that keeps every u_k reachable, plus 2 %: limits bind, nothing is out of reach
    top = (norms / structure.max_thrusts).max()
    limits = top * structure.max_thrusts
    for factor in np.arange(1.0, 0.2, -0.02):
        trial = factor * top * structure.max_thrusts
        if not all(allocator.allocate(u, trial).status.value == "exact" for u in wrenches):
            break
        limits = trial
    return allocator, limits * 1.02, wrenches


Solver = Callable[[np.ndarray], np.ndarray]

#: Points on the unit sphere whose convex hull is the polyhedral inner approximation of a ball.
HULL_POINTS = 32


def inner_polytope(limits: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(C (m, 3n), d (m,)): C F <= d is the convex hull of HULL_POINTS Fibonacci points on each
    sphere |F_i| = T_i (an inner approximation: every point of it is within the ball).
    """
    from scipy.spatial import ConvexHull

    k = np.arange(HULL_POINTS) + 0.5
    z = 1.0 - 2.0 * k / HULL_POINTS
    phi = np.pi * (1.0 + 5**0.5) * k
    points = np.column_stack(
        [np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z]
    )
    facets = ConvexHull(points).equations  # normal . x + offset <= 0
    normals, offsets = facets[:, :3], -facets[:, 3]
    rows = []
    for i in range(n):
        block = np.zeros((len(normals), 3 * n))
        block[:, 3 * i : 3 * i + 3] = normals
        rows.append(block)
    return np.vstack(rows), np.concatenate([offsets * limits[i] for i in range(n)])


def make_dual(allocator: ThrustLimitedAllocator, limits: np.ndarray, warm: bool) -> Solver:
    from modquad_ctrl.priority import allocate_limited  # the solver without the input checks

    state = {"lambda": None}
    matrix, pseudo_inverse = allocator.matrix, allocator.pseudo_inverse

    def solve(u: np.ndarray) -> np.ndarray:
        lam = state["lambda"] if warm else None
        result = allocate_limited(matrix, pseudo_inverse, limits, u, lam)
        if result.iterations:
            state["lambda"] = result.multiplier
        return result.forces.ravel()

    return solve


def make_min_norm(allocator: ThrustLimitedAllocator, limits: np.ndarray) -> Solver:
    return lambda u: allocator.pseudo_inverse @ u


def make_clarabel(
    allocator: ThrustLimitedAllocator, limits: np.ndarray, tight: bool = False
) -> Solver:
    import clarabel

    n = allocator.n
    cols = 3 * n
    p = sp.identity(cols, format="csc")
    q = np.zeros(cols)
    # s = b - A x: equality rows W x = u (zero cone), then (T_i, F_i) in SOC(4) per module
    cone_rows = sp.lil_matrix((4 * n, cols))
    for i in range(n):
        for j in range(3):
            cone_rows[4 * i + 1 + j, 3 * i + j] = -1.0
    a = sp.vstack([sp.csc_matrix(allocator.matrix), cone_rows.tocsc()]).tocsc()
    cone_b = np.zeros(4 * n)
    cone_b[0::4] = limits
    cones = [clarabel.ZeroConeT(6)] + [clarabel.SecondOrderConeT(4)] * n
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    if tight:
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-12
        settings.max_iter = 200

    def solve(u: np.ndarray) -> np.ndarray:
        solver = clarabel.DefaultSolver(p, q, a, np.concatenate([u, cone_b]), cones, settings)
        solution = solver.solve()
        return np.array(solution.x)

    return solve


def _qp_constraints(
    allocator: ThrustLimitedAllocator, limits: np.ndarray, form: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(C, lower, upper) of the inequality part of a QP form: "box" or "hull"."""
    cols = 3 * allocator.n
    if form == "box":
        box = np.repeat(limits / np.sqrt(3.0), 3)
        return np.eye(cols), -box, box
    c, d = inner_polytope(limits, allocator.n)
    return c, np.full(len(d), -1e30), d


def make_osqp(allocator: ThrustLimitedAllocator, limits: np.ndarray, form: str = "box") -> Solver:
    import osqp

    n = allocator.n
    cols = 3 * n
    c, lower, upper = _qp_constraints(allocator, limits, form)
    lower = np.maximum(lower, -1e20)
    a = sp.vstack([sp.csc_matrix(allocator.matrix), sp.csc_matrix(c)]).tocsc()
    solver = osqp.OSQP()
    zeros = np.zeros(6)
    solver.setup(
        sp.identity(cols, format="csc"),
        np.zeros(cols),
        a,
        np.concatenate([zeros, lower]),
        np.concatenate([zeros, upper]),
        verbose=False,
        eps_abs=1e-9,
        eps_rel=1e-9,
        polishing=True,
        warm_starting=True,
        max_iter=20000,
    )

    def solve(u: np.ndarray) -> np.ndarray:
        solver.update(l=np.concatenate([u, lower]), u=np.concatenate([u, upper]))
        result = solver.solve()
        ok = result.info.status_val == osqp.SolverStatus.OSQP_SOLVED
        return np.array(result.x) if ok else np.full(cols, np.nan)

    return solve


def make_daqp(allocator: ThrustLimitedAllocator, limits: np.ndarray, form: str = "box") -> Solver:
    import daqp

    n = allocator.n
    cols = 3 * n
    c, lower, upper = _qp_constraints(allocator, limits, form)
    h = np.eye(cols)
    f = np.zeros(cols)
    a = np.vstack([allocator.matrix, c])  # daqp needs a writable buffer
    sense = np.concatenate(
        [np.full(6, 5, dtype=np.int32), np.zeros(len(upper), dtype=np.int32)]
    )  # 5 = equality

    def solve(u: np.ndarray) -> np.ndarray:
        x, _, flag, _ = daqp.solve(
            h, f, a, np.concatenate([u, upper]), np.concatenate([u, lower]), sense
        )
        return np.array(x) if flag >= 1 else np.full(cols, np.nan)

    return solve


def make_proxsuite(
    allocator: ThrustLimitedAllocator, limits: np.ndarray, form: str = "box"
) -> Solver:
    import proxsuite

    n = allocator.n
    cols = 3 * n
    c, lower, upper = _qp_constraints(allocator, limits, form)
    qp = proxsuite.proxqp.dense.QP(cols, 6, len(upper))
    qp.settings.eps_abs = 1e-9
    qp.settings.verbose = False
    # WARM_START_WITH_PREVIOUS_RESULT segfaults (proxsuite 0.8.0) on an update after an
    # infeasible solve, which the box form has: no warm start
    qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.NO_INITIAL_GUESS
    qp.init(
        np.eye(cols),
        np.zeros(cols),
        np.array(allocator.matrix),
        np.zeros(6),
        np.array(c),
        np.array(lower),
        np.array(upper),
    )

    def solve(u: np.ndarray) -> np.ndarray:
        qp.update(b=u)
        qp.solve()
        ok = qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        return np.array(qp.results.x) if ok else np.full(cols, np.nan)

    return solve


MAKERS: dict[str, Callable[[ThrustLimitedAllocator, np.ndarray], Solver]] = {
    "min_norm": make_min_norm,
    "dual_newton": lambda a, t: make_dual(a, t, True),
    "dual_newton_cold": lambda a, t: make_dual(a, t, False),
    # the same with limits 100 times higher: no limit binds, the pinv fast path and its check
    "fast_path": lambda a, t: make_dual(a, 100.0 * t, True),
    "clarabel": make_clarabel,
    "osqp_box": make_osqp,
    "daqp_box": make_daqp,
    "proxsuite_box": make_proxsuite,
    "osqp_hull": lambda a, t: make_osqp(a, t, "hull"),
    "daqp_hull": lambda a, t: make_daqp(a, t, "hull"),
    "proxsuite_hull": lambda a, t: make_proxsuite(a, t, "hull"),
}


#: The hull QP forms cost 0.1-3 s a cycle: timed on the first HULL_CYCLES cycles, n <= 30 only.
HULL_CYCLES = 10


def time_solver(maker, allocator, limits, wrenches, runs: int) -> tuple[float, np.ndarray]:
    """(median over runs of the median cycle time s, forces (cycles, 3n) of the last run)."""
    medians = []
    for _ in range(runs):
        solve = maker(allocator, limits)
        times, out = [], []
        for u in wrenches:
            start = time.perf_counter()
            x = solve(u)
            times.append(time.perf_counter() - start)
            out.append(x)
        medians.append(statistics.median(times))
    return statistics.median(medians), np.array(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cycles", type=int, default=200)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--sizes", type=int, nargs="+", default=[5, 30, 100])
    parser.add_argument(
        "--sections",
        nargs="+",
        choices=SECTIONS,
        default=list(SECTIONS),
        help="which tables to print (default all)",
    )
    parser.add_argument(
        "--baseline",
        type=Path,
        default=None,
        help="a checkout of another commit: the period section runs its packages too",
    )
    parser.add_argument("--period-json", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.period_json:  # one run of the period section, for the parent (--baseline)
        print(json.dumps(period_times(args.sizes, args.cycles)))
        return 0
    if "solvers" in args.sections:
        solver_table(args)
    if "unconstrained" in args.sections:
        unconstrained_table(args)
    if "unreachable" in args.sections:
        unreachable_table(args)
    if "period" in args.sections:
        period_table(args)
    return 0


SECTIONS = ("solvers", "unconstrained", "unreachable", "period")


def solver_table(args: argparse.Namespace) -> None:
    """The solvers side by side on reachable demands with limits binding."""
    print(
        "solver            n  cycle ms   max|WF-u|   max|F|/T  obj/obj*-1  unsolved  cycles  "
        "binding"
    )
    for n in args.sizes:
        allocator, limits, wrenches = problem(n, args.cycles)
        reference = make_clarabel(allocator, limits, tight=True)
        exact = np.array([reference(u) for u in wrenches])
        exact_norm = np.sum(exact**2, axis=1)
        binding = np.mean(
            np.any(
                np.linalg.norm(
                    (wrenches @ allocator.pseudo_inverse.T).reshape(len(wrenches), n, 3), axis=2
                )
                > limits,
                axis=1,
            )
        )
        for name, maker in MAKERS.items():
            hull = name.endswith("_hull")
            if hull and n > 30:
                continue
            cases = wrenches[:HULL_CYCLES] if hull else wrenches
            try:
                seconds, forces = time_solver(
                    maker, allocator, limits, cases, 1 if hull else args.runs
                )
            except ImportError as error:
                print(f"{name:16s} {n:3d}  not installed ({error})")
                continue
            solved = np.all(np.isfinite(forces), axis=1)
            f = np.where(solved[:, None], forces, 0.0)
            residual = (
                np.abs(f @ allocator.matrix.T - cases)[solved].max()
                if solved.any()
                else float("nan")
            )
            ratio = (
                (np.linalg.norm(f.reshape(len(f), n, 3), axis=2) / limits)[solved].max()
                if solved.any()
                else float("nan")
            )
            # mean relative excess of sum |F_i|^2 over clarabel's at tight tolerances (<0: lower)
            excess = (
                float(np.mean(np.sum(f[solved] ** 2, axis=1) / exact_norm[: len(f)][solved] - 1.0))
                if solved.any()
                else float("nan")
            )
            print(
                f"{name:16s} {n:3d}  {seconds * 1e3:8.3f}  {residual:10.2e}  {ratio:9.6f}  "
                f"{excess:10.2e}  "
                f"{np.count_nonzero(~solved):8d}  {len(f):6d}  {binding:7.0%}"
            )


def unconstrained_table(args: argparse.Namespace) -> None:
    """The controller's whole allocation call when no limit binds."""
    print("\nunconstrained cycle, the controller's whole allocation call (us, best of 5 x 2000):")
    print("n     MinNormAllocator.forces  FaultTolerant min_norm  FaultTolerant thrust_limited")
    for n in args.sizes:
        allocator, limits, wrenches = problem(n, args.cycles)
        u, free = wrenches[0], 100.0 * limits  # no limit binds
        min_norm = FaultTolerantAllocator(allocator.positions, free, "min_norm")
        limited = FaultTolerantAllocator(allocator.positions, free)
        calls = (
            lambda u=u, allocator=allocator: allocator.forces(u),
            lambda u=u, a=min_norm: a.allocate(u),
            lambda u=u, a=limited: a.allocate(u),
        )
        costs = [min(timeit.repeat(call, number=2000, repeat=5)) / 2000 * 1e6 for call in calls]
        print(f"{n:<5d} {costs[0]:24.1f}  {costs[1]:22.1f}  {costs[2]:28.1f}")


#: Demands out of reach of the unreachable table: factors on (f_x, f_y, f_z, tau_x, tau_y, tau_z).
OUT_OF_REACH = {
    "vertical x 2": np.array([1, 1, 2, 1, 1, 1]),
    "lateral x 8": np.array([8, 8, 1, 1, 1, 1]),
    "torque x 4": np.array([1, 1, 1, 4, 4, 4]),
}


def unreachable_table(args: argparse.Namespace) -> None:
    """The lexicographic path on demands out of reach, through the controller's allocator."""
    from level_reference import level_reference  # the test helper (src/modquad_ctrl/test)

    from modquad_ctrl.priority import Priority, PRIORITY_MARGIN, PRIORITY_ORDERS
    from modquad_ctrl.reachability import SEARCH_TOLERANCE

    print(
        "\nunreachable demand (lexicographic path, modquad_ctrl.priority), 20 cycles through the "
        "controller's allocator (warm-started stages); ms per call: wall median / p99, thread CPU "
        "median / p99; kept/s*: the least kept fraction of any level over clarabel's maximum"
    )
    print("order          case            n  wall med   p99  cpu med   p99  kept/s*  statuses")
    for n in args.sizes:
        allocator, limits, wrenches = problem(n, args.cycles)
        for label, factor in OUT_OF_REACH.items():
            cases = wrenches[:20] * factor
            for order in PRIORITY_ORDERS:
                walls, cpus, seen = [], [], set()
                for _ in range(args.runs):
                    calls = FaultTolerantAllocator(
                        allocator.positions, limits, priority=Priority(order)
                    )
                    wall, cpu = _timed(calls, cases)
                    walls += wall
                    cpus += cpu
                worst = np.inf
                for u in cases:
                    method = ThrustLimitedAllocator(allocator.positions, priority=Priority(order))
                    result = method.allocate(u, limits)
                    seen.add(result.status.value)
                    if not result.levels:
                        continue
                    reference = level_reference(
                        allocator.matrix,
                        limits,
                        u,
                        result,
                        max(PRIORITY_MARGIN, SEARCH_TOLERANCE),
                    )
                    for level in reference.levels:
                        if level.best > 1e-9:
                            worst = min(worst, level.kept / level.best)
                print(
                    f"{order:13s}  {label:13s} {n:4d}  {_ms(walls)}  {_ms(cpus)}  "
                    f"{worst:7.4f}  {', '.join(sorted(seen))}"
                )


def _ms(times: list[float]) -> str:
    """'median  p99' in ms."""
    return f"{np.median(times) * 1e3:7.3f} {np.percentile(times, 99) * 1e3:5.2f}"


def _timed(allocator: FaultTolerantAllocator, wrenches: np.ndarray) -> tuple[list, list]:
    """(wall s, thread CPU s) of ``allocator.allocate`` per wrench, in sequence (warm starts)."""
    walls, cpus = [], []
    for u in wrenches:
        cpu0, wall0 = time.thread_time_ns(), time.perf_counter_ns()
        allocator.allocate(u)
        walls.append((time.perf_counter_ns() - wall0) * 1e-9)
        cpus.append((time.thread_time_ns() - cpu0) * 1e-9)
    return walls, cpus


#: The period regimes: limit factor on the benchmark limits, demand factor.
PERIOD_REGIMES = {
    "no limit binding": (100.0, np.ones(6)),
    "limits binding": (1.0, np.ones(6)),
    "out of reach": (1.0, OUT_OF_REACH["vertical x 2"]),
}


def period_times(sizes: list[int], cycles: int) -> dict[str, dict[str, list[float]]]:
    """One run of the period section: {"n regime": {"wall": [...], "cpu": [...]}} (s per call)."""
    out = {}
    for n in sizes:
        allocator, limits, wrenches = problem(n, cycles)
        for regime, (scale, factor) in PERIOD_REGIMES.items():
            calls = FaultTolerantAllocator(allocator.positions, scale * limits)
            wall, cpu = _timed(calls, wrenches * factor)
            out[f"{n} {regime}"] = {"wall": wall, "cpu": cpu}
    return out


def _child(tree: Path, args: argparse.Namespace) -> dict[str, dict[str, list[float]]]:
    """:func:`period_times` in a child process with ``tree``'s modquad packages first."""
    paths = [
        str(tree / "src" / name)
        for name in ("modquad_common", "modquad_opt", "modquad_sim", "modquad_ctrl")
    ]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(paths + [env.get("PYTHONPATH", "")])
    command = [
        sys.executable,
        __file__,
        "--period-json",
        "--cycles",
        str(args.cycles),
        "--sizes",
        *map(str, args.sizes),
    ]
    done = subprocess.run(command, env=env, check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def period_table(args: argparse.Namespace) -> None:
    """The controller's allocation call per period, this tree (and ``--baseline``) alternating."""
    trees = {"this tree": REPO}
    if args.baseline is not None:
        trees = {"baseline": args.baseline.resolve(), "this tree": REPO}
    named = ", ".join(f"{name}: {tree}" for name, tree in trees.items())
    print(
        f"\nper control period, FaultTolerantAllocator.allocate over {args.cycles} cycles, "
        f"{args.runs} runs per tree alternating ({named}); ms per call, median / p99 over all "
        "calls of all runs"
    )
    pooled: dict[str, dict[str, dict[str, list[float]]]] = {name: {} for name in trees}
    for _ in range(args.runs):
        for name, tree in trees.items():
            for key, times in _child(tree, args).items():
                slot = pooled[name].setdefault(key, {"wall": [], "cpu": []})
                slot["wall"] += times["wall"]
                slot["cpu"] += times["cpu"]
    print("tree        n  regime              wall med   p99  cpu med   p99")
    for key in pooled["this tree"]:
        n, regime = key.split(" ", 1)
        for name in trees:
            times = pooled[name][key]
            print(f"{name:10s} {n:>3s}  {regime:18s} {_ms(times['wall'])}  {_ms(times['cpu'])}")


if __name__ == "__main__":
    raise SystemExit(main())
