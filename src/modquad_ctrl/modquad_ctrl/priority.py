"""Thrust-limited allocation with a lexicographic priority when the demand is out of reach.

Reachable demand: min sum |F_i|^2 s.t. W F = u, |F_i| <= T_i (structure frame, N), exactly --
pinv(W) u when it respects every limit (the fast path), else the semi-smooth Newton method on
the 6-D dual of :mod:`.dual_solver`, whose certificate also tells when u is out of reach.

Unreachable demand: the wrench is split into three **levels**, orthogonal subspaces of the
wrench space (structure frame; e = R^T e_z is the world vertical seen in the structure frame,
given by the caller, structure z when not):

* ``weight``: the force along e, f . e (1-D) -- the weight support along **world** z;
* ``torque``: the torque tau (3-D) -- the stabilising torque;
* ``lateral``: the rest of the force, f - (f . e) e (2-D, horizontal in the world).

:data:`PRIORITY_ORDERS` ranks them: ``weight_first`` (weight, torque, lateral) or
``torque_first`` (torque, weight, lateral). With Q_k an orthonormal basis of level k and
d_k = Q_k^T u its demand, stage k = 1, 2, 3 finds

    s_k* = max s in [0, 1]  s.t.  Q_j^T W F = c_j (j < k),
                                  Q_k^T W F = a_k + s (d_k - a_k),   |F_i| <= T_i,

with the levels below k **free** (not pinned at 0), and keeps

    c_k = d_k                          if s_k* = 1 (the level exactly),
    c_k = a_k + s_k (d_k - a_k),  s_k = (1 - margin) s_lo   otherwise,

s_lo the low end of the certified bracket of :func:`.reachability.largest_fraction`
(s_k* (1 - SEARCH_TOLERANCE) <= s_lo <= s_k*). So a cut level keeps at least
(1 - eps) s_k* of its segment, **eps = margin + SEARCH_TOLERANCE** (default
:data:`PRIORITY_MARGIN` + 3e-5), and at most (1 - margin) s_k*.

* The anchor a_k is 0 when the levels above allow this level's component to be 0 (the usual
  case; s_k is then the fraction of the level's demand kept, in its direction). When they do not
  (e.g. the weight cut to its maximum forces the torque of the thrusts that carry it), a_k is the
  level's component of the min-sum-|F|^2 forces of the stage above at its kept point, which is
  reachable by construction; s_k is then the fraction of the way from there to the demand.
* Why the margin: a level cut to its maximum lies on the boundary of the reachable set, where
  nothing is left for the levels below (the boundary is curved: only the forces of that one point
  reach it). Backing off by ``margin`` leaves them room -- it is how much of a saturated level
  may be spent on the ones below. Lower levels therefore get whatever capacity remains; a level
  is 0 only when s_k* = 0, i.e. nothing remains.
* **Refill**: from w = sum_k Q_k c_k (reachable, every level at its kept point), the largest
  r in [0, 1] with w + r (u - w) reachable, so what the lower levels did not use of the margins
  goes back to every level in proportion to its shortfall. The level fractions after it are
  f_k = s_k + r (1 - s_k) >= s_k; the forces are the min-sum-|F|^2 forces of
  w + r (u - w) (W F equals it to 1e-12).

Status (:class:`.allocation.AllocationStatus`): the first level of the order with f_k < 1 --
``weight_limited`` (the user-facing ``weight_not_carried``), ``torque_limited``,
``lateral_limited`` -- or ``exact``. ``scale`` is that level's f_k.

Every stage is an exact reachability search of :mod:`.reachability` (lower end solved, upper end
certified by the support function), so the result is feasible (|F_i| <= T_i) and certified
lexicographic to its tolerances; the tests check each stage against an independent SOCP
(clarabel).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

from .allocation import (
    AllocationError,
    AllocationResult,
    AllocationStatus,
    LevelResult,
    NO_MULTIPLIER,
    ZERO_WRENCH,
)
from .dual_solver import _DualProblem, _radii, _Solve, MAX_ITERATIONS
from .reachability import furthest, SEARCH_TOLERANCE

FloatArray = npt.NDArray[np.float64]

#: The level names, and the orders of :func:`allocate_limited` (module docstring).
LEVELS = ("weight", "torque", "lateral")
PRIORITY_ORDERS: dict[str, tuple[str, str, str]] = {
    "weight_first": ("weight", "torque", "lateral"),
    "torque_first": ("torque", "weight", "lateral"),
}
DEFAULT_ORDER = "weight_first"
#: Share of a cut level's largest reachable fraction given to the levels below it.
PRIORITY_MARGIN = 0.05
#: Structure z: the world vertical of a level structure (when the caller gives none).
STRUCTURE_UP = np.array([0.0, 0.0, 1.0])
STRUCTURE_UP.setflags(write=False)
#: Absolute width in r at which the refill may stop (it returns what the margins left; a gain
#: below this is not worth the Newton steps of a point on the boundary).
REFILL_RESOLUTION = 1e-4

_STATUS_OF_LEVEL = {
    "weight": AllocationStatus.WEIGHT_LIMITED,
    "torque": AllocationStatus.TORQUE_LIMITED,
    "lateral": AllocationStatus.LATERAL_LIMITED,
}


class PriorityError(AllocationError):
    """A priority order, margin or up direction is out of its range."""


def level_bases(up: npt.ArrayLike = STRUCTURE_UP) -> dict[str, FloatArray]:
    """Orthonormal bases (6, m) of the levels for the world vertical ``up`` (3,) (structure
    frame, any positive length): weight [e; 0], torque [0; I], lateral [B; 0] with B (3, 2) an
    orthonormal basis of the plane normal to e.
    """
    e = np.asarray(up, dtype=np.float64)
    length = math.sqrt(float(e @ e)) if e.shape == (3,) else math.nan
    if not (math.isfinite(length) and length > 0.0):
        raise PriorityError(f"up must be a finite non-zero 3-vector, got {np.asarray(up)!r}")
    e = e / length
    # the structure axis least aligned with e, made normal to it, then e x b1
    axis = np.zeros(3)
    axis[int(np.argmin(np.abs(e)))] = 1.0
    b1 = axis - (axis @ e) * e
    b1 /= math.sqrt(float(b1 @ b1))
    b2 = np.cross(e, b1)
    weight, torque, lateral = np.zeros((6, 1)), np.zeros((6, 3)), np.zeros((6, 2))
    weight[:3, 0] = e
    torque[3:, :] = np.eye(3)
    lateral[:3, 0], lateral[:3, 1] = b1, b2
    return {"weight": weight, "torque": torque, "lateral": lateral}


def check_priority(order: str, margin: float) -> None:
    """Raise :class:`PriorityError` unless ``order`` is one of :data:`PRIORITY_ORDERS` and
    0 <= ``margin`` < 1.
    """
    if order not in PRIORITY_ORDERS:
        raise PriorityError(
            f"priority order must be one of {', '.join(PRIORITY_ORDERS)}, got {order!r}"
        )
    if not (math.isfinite(margin) and 0.0 <= margin < 1.0):
        raise PriorityError(f"priority margin must be in [0, 1), got {margin!r}")


@dataclass(frozen=True)
class Priority:
    """What a bounded allocation keeps first of a demand out of reach (module docstring).

    Attributes
    ----------
    order : one of :data:`PRIORITY_ORDERS` ("weight_first" | "torque_first").
    margin : in [0, 1): the share of a cut level's largest reachable fraction given to the
        levels below it.
    """

    order: str = DEFAULT_ORDER
    margin: float = PRIORITY_MARGIN

    def __post_init__(self) -> None:
        check_priority(self.order, self.margin)


DEFAULT_PRIORITY = Priority()


@dataclass(frozen=True, eq=False)
class _Stage:
    """One level's stage once solved: ``level`` its record (``fraction`` = ``kept`` until the
    refill), ``component`` (m,) the kept level coordinates, ``forces`` (n, 3) exact forces of
    this stage's problem at the kept point.
    """

    level: LevelResult
    component: FloatArray
    forces: FloatArray

    @property
    def kept(self) -> float:
        """s_k of the stage."""
        return self.level.kept


#: Warm starts of one stage: (max-fraction mu, exact-solve lambda).
_Starts = tuple[FloatArray | None, FloatArray | None]


def allocate_limited(
    matrix: FloatArray,
    pseudo_inverse: FloatArray,
    limits: npt.ArrayLike,
    wrench: npt.ArrayLike,
    warm_start: FloatArray | None = None,
    up: npt.ArrayLike | None = None,
    order: str = DEFAULT_ORDER,
    margin: float = PRIORITY_MARGIN,
    previous: AllocationResult | None = None,
) -> AllocationResult:
    """Thrust-limited allocation of ``wrench`` (6,) [N; N m] (module docstring).

    Parameters
    ----------
    matrix, pseudo_inverse : (6, 3n) W and (3n, 6) pinv(W) of the usable modules.
    limits : (n,) N, T_i.
    wrench : (6,) u, structure frame, about the mass centre.
    warm_start : (6,) the dual multiplier of the previous cycle (its ``multiplier``).
    up : (3,) the world vertical in the structure frame, R^T e_z (None: structure z).
    order : one of :data:`PRIORITY_ORDERS`.
    margin : share of a cut level's largest reachable fraction given to the levels below.
    previous : the previous cycle's result; its stage multipliers warm-start the stages.
    """
    check_priority(order, margin)
    u = np.asarray(wrench, dtype=np.float64)
    n = matrix.shape[1] // 3
    limits = np.asarray(limits, dtype=np.float64)
    fast = (pseudo_inverse @ u).reshape(n, 3)
    if np.all(np.einsum("ij,ij->i", fast, fast) <= limits**2):
        status = AllocationStatus.EXACT
        return AllocationResult(fast, u.copy(), ZERO_WRENCH, status, 1.0, 0, NO_MULTIPLIER)
    full = _DualProblem(matrix, _radii(limits))
    solve = full.solve(u, warm_start)
    if solve.reachable:
        return _result(
            matrix,
            solve.forces,
            u,
            AllocationStatus.EXACT,
            1.0,
            solve.iterations,
            solve.multiplier,
        )
    bases = level_bases(STRUCTURE_UP if up is None else up)
    names = PRIORITY_ORDERS[order]
    starts: tuple[_Starts, ...] = ((None, None),) * (len(names) + 1)
    if previous is not None and tuple(level.name for level in previous.levels) == names:
        starts = tuple((level.multiplier, level.exact_multiplier) for level in previous.levels)
        starts += ((previous.refill_multiplier, None),)
    return _lexicographic(matrix, full, u, bases, names, margin, solve, starts)


def _lexicographic(
    matrix: FloatArray,
    full: _DualProblem,
    u: FloatArray,
    bases: dict[str, FloatArray],
    names: tuple[str, ...],
    margin: float,
    first: _Solve,
    starts: tuple[_Starts, ...],
) -> AllocationResult:
    """The stages and the refill of the module docstring (``first``: the failed full solve,
    ``starts`` the max-fraction warm starts of the stages and the refill).
    """
    iterations = first.iterations
    rotation = np.hstack([bases[name] for name in names])  # (6, 6), columns in level order
    rotated = rotation.T @ matrix  # rows: the level coordinates in order
    backoff = max(margin, SEARCH_TOLERANCE)
    stages: list[_Stage] = []
    rows = 0
    for index, name in enumerate(names):
        basis = bases[name]
        m = basis.shape[1]
        # the last stage has every row: the full problem, targets mapped back by the rotation
        last = index == len(names) - 1
        problem = full if last else _DualProblem(rotated[: rows + m], full.radii)
        stage, spent = _solve_stage(
            name,
            basis,
            problem,
            rotation if last else None,
            basis.T @ u,
            stages,
            rotated[rows : rows + m],
            0.0 if last else backoff,  # nothing below the last level needs room
            starts[index],
        )
        rows += m
        iterations += spent
        stages.append(stage)
    # refill: when the last level is whole, what the margins of the levels above left goes back
    # to them, from the kept point w (reachable: stages[-1].forces) towards u
    refill, forces, refill_multiplier = 0.0, stages[-1].forces, None
    if stages[-1].kept == 1.0:
        kept_point = rotation @ _stacked(stages)
        end = furthest(
            full, kept_point, u - kept_point, 0.0, (starts[-1][0],), resolution=REFILL_RESOLUTION
        )
        iterations += end.iterations
        refill_multiplier = end.multiplier
        if end.forces is not None:
            refill, forces = end.fraction, end.forces
    fractions = [stage.kept + refill * (1.0 - stage.kept) for stage in stages]
    status, scale = AllocationStatus.EXACT, 1.0
    for stage, fraction in zip(stages, fractions, strict=True):
        if fraction < 1.0:
            status, scale = _STATUS_OF_LEVEL[stage.level.name], fraction
            break
    levels = tuple(
        dataclasses.replace(stage.level, fraction=fraction)
        for stage, fraction in zip(stages, fractions, strict=True)
    )
    return _result(
        matrix,
        forces,
        u,
        status,
        scale,
        iterations,
        NO_MULTIPLIER,
        levels,
        refill,
        refill_multiplier,
    )


def _stacked(stages: list[_Stage]) -> FloatArray:
    return np.concatenate([stage.component for stage in stages]) if stages else np.zeros(0)


def _solve_stage(
    name: str,
    basis: FloatArray,
    problem: _DualProblem,
    to_target: FloatArray | None,
    demand: FloatArray,
    above: list[_Stage],
    level_rows: FloatArray,
    backoff: float,
    start: _Starts,
) -> tuple[_Stage, int]:
    """Stage k of the module docstring. Anchor 0 first (the fraction of the demand, kept in its
    direction) if its kept point is reachable; else the fallback anchor, the level component of
    the stage above's forces (reachable by construction). ``to_target`` maps the stacked level
    coordinates to the problem's target (None: they are the target); ``level_rows`` (m, 3n) is
    Q_k^T W; ``start`` the last cycle's (mu, lambda) of this stage.
    """
    fixed_above = _stacked(above)
    m = demand.shape[0]
    previous = np.zeros((problem.n, 3)) if not above else above[-1].forces

    def target(level: FloatArray, above_too: bool = True) -> FloatArray:
        stacked = np.concatenate([fixed_above if above_too else 0.0 * fixed_above, level])
        return stacked if to_target is None else to_target @ stacked

    iterations = 0
    candidates = [(np.zeros(m), True)]
    if above:
        candidates.append((level_rows @ previous.ravel(), False))
    tiny = (1e-13 * (1.0 + float(np.abs(demand).max()))) ** 2
    for anchor, anchor_zero in candidates:
        fixed, shortfall = target(anchor), demand - anchor
        from_previous = not above or not anchor_zero  # ``previous`` produces ``fixed``
        if float(shortfall @ shortfall) <= tiny:  # the anchor is the demand
            forces: FloatArray | None = previous
            exact = None
            if not from_previous:
                solve = problem.solve(fixed, start[1], MAX_ITERATIONS)
                iterations += solve.iterations
                forces = solve.forces if solve.reachable else None
                exact = solve.multiplier
            if forces is not None:
                level = LevelResult(
                    name, basis, demand, anchor, anchor_zero, 1.0, 1.0, 1.0, None, exact
                )
                return _Stage(level, demand, forces), iterations
            continue
        end = furthest(
            problem, fixed, target(shortfall, above_too=False), backoff, (start[0],), start[1]
        )
        iterations += end.iterations
        kept, forces = end.fraction, end.forces
        if forces is None and from_previous:
            kept, forces = 0.0, previous  # nothing beyond the anchor: keep it
        if forces is not None:
            component = demand if kept == 1.0 else anchor + kept * shortfall
            level = LevelResult(
                name,
                basis,
                demand,
                anchor,
                anchor_zero,
                kept,
                end.bound,
                kept,
                end.multiplier,
                end.exact_multiplier,
            )
            return _Stage(level, component, forces), iterations
    raise AssertionError("the fallback anchor is always reachable")  # pragma: no cover


def _result(
    matrix: FloatArray,
    forces: FloatArray,
    u: FloatArray,
    status: AllocationStatus,
    scale: float,
    iterations: int,
    multiplier: FloatArray,
    levels: tuple[LevelResult, ...] = (),
    refill: float = 1.0,
    refill_multiplier: FloatArray | None = None,
) -> AllocationResult:
    allocated = matrix @ forces.ravel()
    return AllocationResult(
        forces,
        allocated,
        u - allocated,
        status,
        scale,
        iterations,
        multiplier,
        levels,
        refill,
        refill_multiplier,
    )


__all__ = [
    "DEFAULT_ORDER",
    "DEFAULT_PRIORITY",
    "Priority",
    "LEVELS",
    "PRIORITY_MARGIN",
    "PRIORITY_ORDERS",
    "PriorityError",
    "STRUCTURE_UP",
    "allocate_limited",
    "check_priority",
    "level_bases",
]
