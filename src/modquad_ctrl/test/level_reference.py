"""Independent check of every priority level of :mod:`modquad_ctrl.priority` by SOCPs (clarabel).

For a result of ``allocate_limited`` on an unreachable demand, :func:`level_reference` recomputes
from the problem alone (W, the limits, u, the level bases) and the kept components of the levels
above -- never the allocator's internals:

* per level k, s_k* = max s with the levels above at their kept components, this level at
  a_k + s (d_k - a_k), the levels below free (clarabel, :func:`max_fraction_socp`);
* when the allocator left anchor 0, that anchor 0 could not give the kept point: the kept point
  (1 - margin) s0* d_k of anchor 0 is out of reach (or s0* <= 0);
* the anchor itself: the level-k component of the min-sum-|F|^2 forces (clarabel) at the kept
  point of the levels above;
* the refill: r* = max r with w + r (u - w) reachable, w the levels' kept point;
* the allocated wrench W F against w + r (u - w), and every |F_i| <= T_i.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from reference_socp import max_fraction_socp as _max_fraction_socp
from reference_socp import min_norm_socp

from modquad_ctrl.allocation import AllocationError, AllocationResult
from modquad_ctrl.dual_solver import RADIUS_MARGIN


def max_fraction_socp(*args: object) -> float:
    """:func:`reference_socp.max_fraction_socp` at the given tolerance, else at clarabel's
    defaults (a slice of the reachable set only ~1e-5 wide, as a margin of 0 leaves, can stall
    clarabel at 1e-10).
    """
    try:
        return _max_fraction_socp(*args)  # type: ignore[arg-type]
    except AllocationError:
        return _max_fraction_socp(*args[:4])  # type: ignore[arg-type]


@dataclass(frozen=True)
class LevelCheck:
    """One level against its SOCP: ``kept`` (the allocator's s_k), ``best`` (clarabel's s_k*),
    ``bound`` (the allocator's certified upper end), ``anchor_error`` (|a_k - clarabel's anchor|,
    0 for anchor 0), ``zero_rejected`` (for a fallback anchor: clarabel agrees anchor 0 failed).
    """

    name: str
    kept: float
    best: float
    bound: float
    anchor_error: float
    zero_rejected: bool


@dataclass(frozen=True)
class Reference:
    """All checks of one result (:func:`level_reference`)."""

    levels: tuple[LevelCheck, ...]
    refill: float
    refill_best: float
    wrench_error: float  # |W F - (w + r (u - w))|
    limit_excess: float  # max |F_i| - T_i (<= 0)


def kept_components(result: AllocationResult) -> list[np.ndarray]:
    """The kept level coordinates c_k of each level (d_k when kept whole)."""
    return [
        level.demand.copy()
        if level.kept == 1.0
        else level.anchor + level.kept * (level.demand - level.anchor)
        for level in result.levels
    ]


def level_reference(
    matrix: np.ndarray,
    limits: np.ndarray,
    wrench: np.ndarray,
    result: AllocationResult,
    margin: float,
    tolerance: float = 1e-10,
) -> Reference:
    """The checks of the module docstring (radii with the allocator's rounding margin)."""
    radii = np.asarray(limits, dtype=np.float64) * (1.0 - RADIUS_MARGIN)
    components = kept_components(result)
    checks = []
    rows: list[np.ndarray] = []
    for index, level in enumerate(result.levels):
        above = np.concatenate(components[:index]) if index else np.zeros(0)
        stacked = np.vstack(rows + [level.basis.T]) @ matrix
        m = level.demand.shape[0]
        zeros_above = np.zeros(above.shape[0])
        best = max_fraction_socp(
            stacked,
            radii,
            np.concatenate([above, level.anchor]),
            np.concatenate([zeros_above, level.demand - level.anchor]),
            tolerance,
        )
        anchor_error, zero_rejected = 0.0, True
        if not level.anchor_zero:
            top = max_fraction_socp(
                stacked,
                radii,
                np.concatenate([above, np.zeros(m)]),
                np.concatenate([zeros_above, level.demand]),
                tolerance,
            )
            zero_rejected = not top > 0.0
            if not zero_rejected:  # is the kept point of anchor 0 out of reach?
                point = (1.0 - margin) * top * level.demand
                forces, status = min_norm_socp(
                    stacked, radii, np.concatenate([above, point]), tolerance
                )
                zero_rejected = forces is None and "Infeasible" in status
            previous = np.vstack(rows) @ matrix
            forces, _ = min_norm_socp(previous, radii, above, tolerance)
            assert forces is not None, "the kept point of the levels above is reachable"
            anchor = level.basis.T @ matrix @ forces.ravel()
            anchor_error = float(np.linalg.norm(anchor - level.anchor))
        checks.append(
            LevelCheck(level.name, level.kept, best, level.bound, anchor_error, zero_rejected)
        )
        rows.append(level.basis.T)
    rotation = np.hstack([level.basis for level in result.levels])
    kept_point = rotation @ np.concatenate(components)
    refill_best = 0.0  # a cut last level is at its maximum: no refill from there
    if result.levels[-1].kept == 1.0:
        refill_best = max_fraction_socp(matrix, radii, kept_point, wrench - kept_point, tolerance)
    target = kept_point + result.refill * (wrench - kept_point)
    return Reference(
        tuple(checks),
        result.refill,
        refill_best,
        float(np.linalg.norm(result.wrench - target)),
        float(np.max(np.linalg.norm(result.forces, axis=1) - limits)),
    )
