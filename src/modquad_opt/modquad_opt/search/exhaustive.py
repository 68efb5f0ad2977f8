"""Exact enumeration baseline: the global optimum over every connected planar layout.

The paper (Sec. V) compares its GA with a "classic enumeration-based method". Here that baseline
is exact: a planar layout of n labelled modules is a fixed polyomino of n cells (distinct up to
translation, OEIS A001168, see :mod:`modquad_opt.model.polyomino`) times an assignment of the
modules to its cells (n! of them), so there are ``count_layouts(n) = n! * A001168(n)`` layouts.
The fitness (:mod:`modquad_opt.model.fitness`, collinear = -inf) is maximised over all of them.
Work is cut only where the cut provably loses nothing:

1. **Reflections and the 180 degree rotation.** Module inertias are principal moments in the frame
   axes (diagonal). Mapping every cell by x -> -x, y -> -y or both flips the sign of the xy
   moment sums (sum x y, sum m x y) and nothing else, which conjugates both 2x2 xy blocks (of
   J_S and of D_hat D_hat^T) by diag(1, -1): the singular values of D_bar, hence the fitness, are
   unchanged. The hover allocation is the same thrust per module (the mirrored solution). So one
   shape per orbit of this 4-element group suffices.
2. **90 degree rotations** also swap the x and y moment sums. That equals swapping the summed own
   moments sum_i Jx_i and sum_i Jy_i of the modules (the only way module inertias enter J_S), so it
   leaves the fitness unchanged exactly when sum_i Jx_i == sum_i Jy_i -- in particular when every
   module has Jx == Jy (xy-isotropic, as in the shipped inventories and
   :func:`module_model.random_inventory`). Then one shape per orbit of the 8-element dihedral group
   (a free polyomino, OEIS A000105) suffices; otherwise the 4-element group is used.
3. **Interchangeable modules.** Module inertias enter the fitness only through their sum over all
   modules, which no assignment changes; so two modules of equal mass give the same fitness when
   swapped, and the same hover margin if their max thrusts are equal too. Only distinct
   assignments (multiset permutations of the classes of equal mass, and equal max thrust when the
   hover constraint is on) are enumerated: n!/prod(k_c!) per shape. Five equal modules: 1.
4. **Collinear shapes** are under-actuated whatever the assignment (-inf from the shape alone) and
   are not evaluated.

For one shape with geometric-centred cells (u_k, v_k) the unit-weight moments are shape-only and
the mass-weighted ones are one matrix product ``(A, n) masses @ (n, 5) [u, v, u^2, v^2, uv]``; the
moments about each assignment's mass centre follow by the parallel-axis theorem and go through
the closed form of :func:`fitness.terms_from_moments` in bulk.
"""

from __future__ import annotations

from dataclasses import dataclass
import itertools
import math

import numpy as np
import numpy.typing as npt

from modquad_common.geometry import GRAVITY
from modquad_common.structure import is_collinear, normalize_cells
from modquad_opt.errors import ExhaustiveTooLargeError, SettingsError
from modquad_opt.model import polyomino
from modquad_opt.model.fitness import (
    evaluate_cells,
    FitnessBatch,
    FitnessModel,
    Moments,
    terms_from_moments,
)

from .optimizer import Budget, OptimizerResult, Progress, ProgressCallback, StopReason, UNLIMITED

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

#: Default largest n. With all masses distinct n = 9 evaluates 1285 * 9! = 4.7e8 layouts (one to
#: two minutes) and n = 10 4655 * 10! = 1.7e10 (about an hour), far fewer if modules are equal.
DEFAULT_MAX_MODULES = 10
#: Layouts per second of this implementation, measured by benchmarks/bench_exhaustive.py on the
#: shared 2-core development machine; only used to estimate run times in error messages.
LAYOUTS_PER_SECOND = 5.0e6
# Assignments per vectorised block: keeps the (block,) temporaries of the closed form in cache,
# and keeps the (5, n) @ (n, block) product below OpenBLAS's multithreading threshold
# (m n k <= 262144): a threaded product of this skinny shape is up to 5x slower on a busy machine.
_BLOCK = 4096
# Precompute the (A, n) mass matrix of all assignments below this many entries (8 bytes each).
_MASS_MATRIX_ENTRIES = 8_000_000


@dataclass(frozen=True)
class ExhaustiveSettings:
    """Settings of the exact enumeration baseline.

    Attributes
    ----------
    hover_constraint : bool
        If True, only layouts whose minimum-norm hover allocation keeps every module within its
        max thrust (``fitness.hover_margins_cells >= 0``) count. Default False (the paper's
        baseline has no thrust limit).
    max_modules : int
        Largest n accepted, 1..``polyomino.MAX_CELLS``; above it :func:`run_exhaustive` raises
        :class:`ExhaustiveTooLargeError` with the estimated number of layouts and run time.
    symmetry_cuts : bool
        True (default) applies the exact cuts of the module docstring. False enumerates all fixed
        polyominoes times all n! assignments: the uncut reference, for benchmarks.
    """

    hover_constraint: bool = False
    max_modules: int = DEFAULT_MAX_MODULES
    symmetry_cuts: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.hover_constraint, bool):
            raise SettingsError(f"hover_constraint must be a bool, got {self.hover_constraint!r}")
        if not isinstance(self.symmetry_cuts, bool):
            raise SettingsError(f"symmetry_cuts must be a bool, got {self.symmetry_cuts!r}")
        if (
            not isinstance(self.max_modules, (int, np.integer))
            or isinstance(self.max_modules, bool)
            or not 1 <= self.max_modules <= polyomino.MAX_CELLS
        ):
            raise SettingsError(
                f"max_modules must be an integer in 1..{polyomino.MAX_CELLS}, got "
                f"{self.max_modules!r}"
            )


def count_layouts(n: int) -> int:
    """Layouts of n labelled modules: n! * A001168(n) (what the exhaustive search represents)."""
    return math.factorial(n) * polyomino.fixed_count(n)


def xy_isotropic(model: FitnessModel) -> bool:
    """True when 90 degree rotations leave the fitness unchanged: sum Jx == sum Jy (as summed by
    the fitness).
    """
    own = model.inertias.sum(axis=0)
    return bool(own[0] == own[1])


def _module_classes(model: FitnessModel, hover_constraint: bool) -> IntArray:
    """Class label per module, (n,): equal labels are interchangeable (cut 3)."""
    keys = model.masses[:, None]
    if hover_constraint:
        keys = np.stack([model.masses, model.max_thrusts], axis=1)
    _, labels = np.unique(keys, axis=0, return_inverse=True)
    return labels.reshape(-1).astype(np.int64)


def distinct_assignments(labels: npt.ArrayLike) -> IntArray:
    """Every distinct assignment of modules to n cells when modules of equal label are
    interchangeable.

    Parameters
    ----------
    labels : int array (n,)
        Class of each module.

    Returns
    -------
    int8 array (n! / prod_c k_c!, n)
        ``a[r, k]`` = 0-based module at cell k in assignment r. Within a class, modules fill the
        class's cells in increasing module order (one representative per multiset permutation).
        All distinct labels give all n! permutations.
    """
    labels = np.asarray(labels).reshape(-1)
    n = labels.shape[0]
    # int8 (n <= polyomino.MAX_CELLS): 10! assignments of 10 modules take 36 MB, not 290 MB.
    assign = np.full((1, n), -1, dtype=np.int8)
    for cls in np.unique(labels):
        members = np.flatnonzero(labels == cls)
        free = np.nonzero(assign < 0)[1].reshape(assign.shape[0], -1)  # free cells, ascending
        combos = np.array(list(itertools.combinations(range(free.shape[1]), members.size)))
        cells = free[:, combos].reshape(-1, members.size)  # (A * C, k)
        assign = np.repeat(assign, combos.shape[0], axis=0)
        assign[np.arange(assign.shape[0])[:, None], cells] = members.astype(np.int8)
    return assign


def layout_cells(shape: npt.ArrayLike, assignments: npt.ArrayLike) -> IntArray:
    """Module cells (A, n, 2) of a shape (n, 2) under assignments (A, n) (module at each cell)."""
    shape = np.asarray(shape, dtype=np.int64)
    assignments = np.asarray(assignments, dtype=np.int64)
    out = np.empty(assignments.shape + (2,), dtype=np.int64)
    out[np.arange(assignments.shape[0])[:, None], assignments] = shape[None]
    return out


@dataclass(frozen=True)
class _ShapeGeometry:
    """Shape-only quantities of one polyomino, in m about its geometric centre."""

    features: npt.NDArray[np.float64]  # (5, n): u, v, u^2, v^2, uv, m and m^2
    suu: float  # m^2
    svv: float
    suv: float

    @classmethod
    def of(cls, shape: npt.ArrayLike, module_size: float) -> _ShapeGeometry:
        c = np.asarray(shape, dtype=np.float64) * module_size
        u = c[:, 0] - c[:, 0].mean()
        v = c[:, 1] - c[:, 1].mean()
        features = np.stack([u, v, u * u, v * v, u * v])
        return cls(features, float(u @ u), float(v @ v), float(u @ v))


def _moments(
    geom: _ShapeGeometry, masses_t: np.ndarray, model: FitnessModel
) -> tuple[Moments, FloatArray, FloatArray]:
    """Moment sums about each assignment's mass centre (m^2 and kg m^2) and the offset (du, dv)
    of the mass centre from the geometric centre (m). ``masses_t`` (n, A): mass at cell k in
    assignment r is ``masses_t[k, r]`` (cells-major keeps every row below contiguous).
    """
    n = masses_t.shape[0]
    total = model.total_mass
    w = geom.features @ masses_t  # (5, A)
    du = w[0] / total
    dv = w[1] / total
    # Parallel axis: sum (u - du)^2 = suu + n du^2 (sum u = 0);
    # sum m (u - du)^2 = sum m u^2 - M du^2.
    ndu = n * du
    ndv = n * dv
    mdu = total * du
    mdv = total * dv
    sxx = geom.suu + ndu * du
    syy = geom.svv + ndv * dv
    sxy = geom.suv + ndu * dv
    wxx = w[2] - mdu * du
    wyy = w[3] - mdv * dv
    wxy = w[4] - mdu * dv
    return (sxx, syy, sxy, wxx, wyy, wxy), du, dv


def shape_fitness(
    shape: npt.ArrayLike, mass_matrix: npt.ArrayLike, model: FitnessModel
) -> FitnessBatch:
    """Fitness of one shape under many assignments, vectorised (the inner loop of the search).

    Parameters
    ----------
    shape : int array (n, 2)
        Cells of the polyomino.
    mass_matrix : float array (A, n)
        ``mass_matrix[r, k]`` = mass (kg) of the module at cell k in assignment r.
    model : FitnessModel
        Supplies summed own inertias, module size and weights (its masses are not re-read).

    Returns
    -------
    FitnessBatch of arrays (A,), equal to :func:`fitness.evaluate_cells` of the same layouts.
    """
    shape = np.asarray(shape)
    mass_matrix = np.asarray(mass_matrix, dtype=np.float64)
    moments, du, dv = _moments(_ShapeGeometry.of(shape, model.module_size), mass_matrix.T, model)
    collinear = np.full(mass_matrix.shape[0], bool(is_collinear(shape)))
    n = shape.shape[0]  # sum u = 0 about the geometric centre: first moments are -n du, -n dv
    return terms_from_moments(*moments, model, collinear, -n * du, -n * dv)


def shape_hover_margins(
    shape: npt.ArrayLike,
    mass_matrix: npt.ArrayLike,
    thrust_matrix: npt.ArrayLike,
    model: FitnessModel,
) -> npt.NDArray[np.float64]:
    """Hover thrust margins (A,), N, of one non-collinear shape under many assignments.

    The minimum-norm hover forces are vertical, f_k = a + b u_k + c v_k (u, v about the geometric
    centre); sum f = M g gives a = M g / n and the zero-torque conditions about the mass centre
    give [[suu, suv], [suv, svv]] [b, c] = M g (du, dv), with (du, dv) the mass centre offset: the
    same allocation as :func:`fitness.hover_thrusts_cells`. ``thrust_matrix[r, k]`` is the max
    thrust (N) of the module at cell k; the margin is min_k (max thrust - |f_k|).
    """
    shape = np.asarray(shape)
    if is_collinear(shape):
        raise ValueError("shape_hover_margins needs a non-collinear shape")
    geom = _ShapeGeometry.of(shape, model.module_size)
    mass_t = np.asarray(mass_matrix, dtype=np.float64).T
    return _hover_margins(geom, mass_t, np.asarray(thrust_matrix, dtype=np.float64).T, model)


def _hover_margins(
    geom: _ShapeGeometry, masses_t: np.ndarray, thrusts_t: np.ndarray, model: FitnessModel
) -> FloatArray:
    """Margins (A,) from cells-major (n, A) mass and max-thrust matrices."""
    n = masses_t.shape[0]
    weight = model.total_mass * GRAVITY
    _, du, dv = _moments(geom, masses_t, model)
    det = geom.suu * geom.svv - geom.suv**2
    b = weight * (geom.svv * du - geom.suv * dv) / det  # N / m
    c = weight * (geom.suu * dv - geom.suv * du) / det
    forces = weight / n + geom.features[0][:, None] * b + geom.features[1][:, None] * c  # (n, A)
    return np.min(thrusts_t - np.abs(forces), axis=0)


@dataclass(frozen=True)
class ExhaustivePlan:
    """What one exhaustive run enumerates.

    Attributes
    ----------
    shapes : int array (S, n, 2)
        Non-collinear orbit representatives to evaluate (all non-collinear fixed polyominoes when
        ``symmetry_cuts`` is off).
    group_order : int
        1 (no cuts), 4 (reflections + 180 degree rotation) or 8 (dihedral).
    assignments : int8 array (A, n)
        Assignments evaluated per shape (0-based module index at each cell).
    layouts_evaluated : int
        S * A, the fitness evaluations of the run.
    layouts_represented : int
        n! * A001168(n), all layouts of n labelled modules.
    """

    shapes: IntArray
    group_order: int
    assignments: IntArray
    layouts_evaluated: int
    layouts_represented: int


def _group_order(model: FitnessModel, settings: ExhaustiveSettings) -> int:
    if not settings.symmetry_cuts:
        return 1
    return 8 if xy_isotropic(model) else 4


def estimate_evaluations(model: FitnessModel, settings: ExhaustiveSettings) -> int:
    """Layouts a run would evaluate, without enumerating (orbit counts from OEIS tables)."""
    n = model.n
    order = _group_order(model, settings)
    shapes = polyomino.fixed_count(n) if order == 1 else polyomino.orbit_count_estimate(n, order)
    labels = _module_classes(model, settings.hover_constraint)
    if settings.symmetry_cuts:
        per_shape = math.factorial(n)
        for count in np.bincount(labels):
            per_shape //= math.factorial(int(count))
    else:
        per_shape = math.factorial(n)
    return shapes * per_shape


def plan_exhaustive(
    model: FitnessModel, settings: ExhaustiveSettings | None = None
) -> ExhaustivePlan:
    """Enumerate the shapes and assignments of a run; raises ExhaustiveTooLargeError if n is
    above ``settings.max_modules`` (None: the default ExhaustiveSettings) and SettingsError for
    passive modules.
    """
    settings = ExhaustiveSettings() if settings is None else settings
    n = model.n
    if model.n_actuated < n:
        # Its shape-level moments give every cell a D_hat column and its classes ignore thrust.
        raise SettingsError(
            f"the exhaustive baseline models actuated modules only, and {n - model.n_actuated} "
            "of these are passive (max_thrust 0); use method exact (branch-and-bound), which "
            "supports them"
        )
    if n > settings.max_modules:
        layouts = estimate_evaluations(model, settings)
        raise ExhaustiveTooLargeError(
            f"exhaustive search over n = {n} modules exceeds max_modules = "
            f"{settings.max_modules}: "
            f"{count_layouts(n):.3g} layouts, about {layouts:.3g} to evaluate after the exact "
            "cuts, "
            f"roughly {_duration(layouts / LAYOUTS_PER_SECOND)} at {LAYOUTS_PER_SECOND:.0e} "
            "layouts/s"
        )
    order = _group_order(model, settings)
    if order == 1:
        shapes = polyomino.fixed_polyominoes(n)
        assignments = distinct_assignments(np.arange(n))
    else:
        shapes, _ = polyomino.orbit_representatives(n, order)
        assignments = distinct_assignments(_module_classes(model, settings.hover_constraint))
    shapes = shapes[~np.atleast_1d(is_collinear(shapes))]
    return ExhaustivePlan(
        shapes=shapes,
        group_order=order,
        assignments=assignments,
        layouts_evaluated=int(shapes.shape[0] * assignments.shape[0]),
        layouts_represented=count_layouts(n),
    )


def _duration(seconds: float) -> str:
    for unit, size in (("years", 3.15e7), ("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"


def run_exhaustive(
    model: FitnessModel,
    settings: ExhaustiveSettings | None = None,
    rng: np.random.Generator | None = None,
    budget: Budget = UNLIMITED,
    progress: ProgressCallback | None = None,
) -> OptimizerResult:
    """Global optimum of the fitness over all planar layouts (see the module docstring).

    Parameters
    ----------
    model : FitnessModel
    settings : ExhaustiveSettings or None
        None: the defaults.
    rng : numpy Generator or None
        Unused (the search is deterministic); accepted for the common optimizer signature.
    budget : Budget
        Started at the call; checked after every block of assignments (the first always runs).
    progress : callable or None
        Called with a :class:`Progress` after every shape (generation = shapes done).

    Returns
    -------
    OptimizerResult
        ``cells`` (n, 2), module 1 at (0, 0), and ``fitness`` (by :func:`fitness.evaluate_cells`)
        of the best layout; ``evaluations`` = layouts evaluated (see :func:`count_layouts` for the
        number represented); ``generations`` = shapes completed; ``best_fitness_history[k]`` /
        ``best_cells_history[k]`` = best after shape k + 1. ``stopped_by`` is "complete" when
        every shape was evaluated (the result is the exact global optimum, the first maximiser in
        enumeration order on ties), otherwise "time_limit" or "cancelled": then the result is only
        the best of the layouts evaluated so far, NOT the global optimum. If no layout qualifies
        (n < 3, or no layout can hover under ``hover_constraint``), fitness is -inf and cells is
        the first layout considered.
    """
    del rng  # deterministic
    timer = budget.start()
    settings = ExhaustiveSettings() if settings is None else settings
    plan = plan_exhaustive(model, settings)
    n = model.n
    if plan.shapes.shape[0] == 0:  # n <= 2: every layout is collinear
        chain = np.stack([np.arange(n), np.zeros(n, dtype=np.int64)], axis=1)
        return OptimizerResult(chain, -np.inf, 0, 0, (-np.inf,), (chain,), StopReason.COMPLETE)

    assignments = plan.assignments
    count = assignments.shape[0]
    precompute = count * n <= _MASS_MATRIX_ENTRIES
    # Cells-major (n, A) matrices: mass / max thrust of the module at cell k in assignment r.
    masses = model.masses[assignments.T] if precompute else None
    thrusts = (
        model.max_thrusts[assignments.T] if (precompute and settings.hover_constraint) else None
    )

    best_fitness = -np.inf
    best_cells = layout_cells(plan.shapes[0], assignments[:1])[0]
    history: list[float] = []
    cells_history: list[IntArray] = []
    evaluations = 0
    completed = 0
    stopped_by = StopReason.COMPLETE
    no_collinear = np.zeros(min(count, _BLOCK), dtype=bool)  # collinear shapes are not in plan
    for shape in plan.shapes:
        geom = _ShapeGeometry.of(shape, model.module_size)
        for start in range(0, count, _BLOCK):
            stop = min(start + _BLOCK, count)
            block = slice(start, stop)
            mass_block = (
                masses[:, block] if masses is not None else model.masses[assignments[block].T]
            )
            moments, du, dv = _moments(geom, mass_block, model)
            values = terms_from_moments(
                *moments, model, no_collinear[: stop - start], -model.n * du, -model.n * dv
            ).fitness
            if settings.hover_constraint:
                thrust_block = (
                    thrusts[:, block]
                    if thrusts is not None
                    else model.max_thrusts[assignments[block].T]
                )
                feasible = _hover_margins(geom, mass_block, thrust_block, model) >= 0.0
                values = np.where(feasible, values, -np.inf)
            evaluations += stop - start
            top = int(np.argmax(values))
            if values[top] > best_fitness:
                best_fitness = float(values[top])
                best_cells = layout_cells(shape, assignments[start + top : start + top + 1])[0]
            completed += stop == count
            if evaluations < plan.layouts_evaluated:
                reason = timer.exhausted()
                if reason is not None:
                    stopped_by = reason
                    break
        history.append(best_fitness)
        cells_history.append(normalize_cells(best_cells))
        if progress is not None:
            progress(Progress(completed, best_fitness, evaluations, timer.elapsed()))
        if stopped_by != StopReason.COMPLETE:
            break

    best_cells = normalize_cells(best_cells)
    if np.isfinite(best_fitness):
        # Report the fitness by the shared evaluator (agrees with the bulk form to ~1e-15).
        exact = float(evaluate_cells(best_cells, model).fitness[0])
        history = [exact if h == best_fitness else h for h in history]
        best_fitness = exact
    return OptimizerResult(
        cells=best_cells,
        fitness=best_fitness,
        evaluations=evaluations,
        generations=completed,
        best_fitness_history=tuple(history),
        best_cells_history=tuple(cells_history),
        stopped_by=stopped_by,
    )
