"""Thrust-limited allocation: min sum |F_i|^2 s.t. W F = u and |F_i| <= T_i (one cone per module).

Solver (an exact active-set method on the 6-dimensional dual, chosen over clarabel / osqp / daqp /
proxsuite by ``benchmarks/bench_allocation.py``): the Lagrangian of

    min 1/2 sum |F_i|^2   s.t.  W F = u,  |F_i| <= T_i

is minimised over each F_i in closed form by the projection of W_i^T lambda onto the ball of
radius T_i, F_i(lambda) = W_i^T lambda min(1, T_i / |W_i^T lambda|). The dual function
g(lambda) = u^T lambda - sum h_i(W_i^T lambda) (h_i the Huber-like conjugate of the ball) is
concave and C^1 in only 6 variables, with gradient u - W F(lambda) and generalised Hessian
-sum W_i J_i W_i^T (J_i = I inside the ball, T_i/|v| (I - v v^T/|v|^2) on it). A damped
semi-smooth Newton iteration on lambda therefore finds the KKT point: W F(lambda) = u to machine
precision, every |F_i| <= T_i by construction (a projection), and when no limit binds the answer
is W^T (W W^T)^{-1} u = pinv(W) u. The previous cycle's lambda warm-starts it (1-3 iterations in
flight). When the fast path pinv(W) u already respects every limit, that is returned unchanged.

Reachability certificate: the reachable wrench set R = {W F : |F_i| <= T_i} is convex with support
function s_R(d) = sum T_i |W_i^T d|. Any lambda with u^T lambda > s_R(lambda) proves u is not in R
(the dual is unbounded along it); the iteration checks it every step.

Priority when u is not reachable (documented in the README): the result is the reachable wrench
that keeps, in this order, (1) the torque, (2) the vertical force (structure z), (3) the lateral
force (structure x, y) -- each as a largest reachable fraction of its demand, found by bisection:

* u(s) = (s f_xy, f_z, tau): if u(0) is reachable, the largest s in [0, 1] (lateral_limited);
* else (0, 0, k f_z, tau): the largest k in [0, 1] -- the weight is not carried, the attitude is
  kept and the structure descends level (vertical_limited);
* else (0, 0, 0, r tau): the largest r in [0, 1] (torque_limited).

The wrench error u - W F is reported with the status.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Relative tolerance of the dual residual |u - W F| / max(1, |u|) (the KKT point).
RESIDUAL_TOLERANCE = 1e-12
#: Newton iterations before a wrench is declared (numerically) unreachable.
MAX_ITERATIONS = 60
#: Bisection steps of the priority scaling (fraction resolved to 2^-14 ~ 6e-5).
BISECTION_STEPS = 14
#: Newton iterations of one bisection trial (an unconverged trial counts as unreachable, which
#: only makes the kept fraction smaller, never a limit exceeded).
BISECTION_ITERATIONS = 15
#: Radii shrink by this relative margin so rounding never puts |F_i| above T_i.
RADIUS_MARGIN = 4e-16


_ZERO_WRENCH = np.zeros(6)
_ZERO_WRENCH.setflags(write=False)
_NO_MULTIPLIER = np.full(6, np.nan)  # fast path: no dual solve, no warm start to give
_NO_MULTIPLIER.setflags(write=False)


class AllocationStatus(enum.Enum):
    """How the allocated wrench relates to the demanded one."""

    EXACT = "exact"  # W F = u (limits respected)
    LATERAL_LIMITED = "lateral_limited"  # torque and vertical exact, lateral force scaled down
    VERTICAL_LIMITED = "vertical_limited"  # torque exact, weight not carried, no lateral force
    TORQUE_LIMITED = "torque_limited"  # even the torque alone is out of reach (scaled down)


@dataclass(frozen=True, eq=False)
class LimitedResult:
    """One thrust-limited allocation.

    Attributes
    ----------
    forces : (n, 3) N, structure frame; |F_i| <= T_i.
    wrench : (6,) W F, the allocated wrench [N; N m].
    error : (6,) demanded minus allocated wrench.
    status : :class:`AllocationStatus`.
    scale : the fraction of the limited group that was kept (1 when exact).
    iterations : Newton iterations spent (0: fast path).
    multiplier : (6,) dual lambda of the last solve (warm start of the next cycle).
    """

    forces: FloatArray
    wrench: FloatArray
    error: FloatArray
    status: AllocationStatus
    scale: float
    iterations: int
    multiplier: FloatArray


@dataclass(frozen=True)
class _Solve:
    forces: FloatArray
    multiplier: FloatArray
    reachable: bool
    iterations: int


def project_to_balls(
    vectors: FloatArray, radii: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(projections (n, 3), norms (n,), active mask (n,)) of rows of ``vectors`` onto balls."""
    norms = np.sqrt(np.einsum("ij,ij->i", vectors, vectors))
    active = norms > radii
    scale = np.ones_like(norms)
    scale[active] = radii[active] / norms[active]
    return vectors * scale[:, None], norms, active


def solve_dual(
    matrix: FloatArray,
    radii: FloatArray,
    wrench: FloatArray,
    start: FloatArray | None = None,
    max_iterations: int = MAX_ITERATIONS,
) -> _Solve:
    """Semi-smooth Newton on the dual (module docstring); ``matrix`` (m, 3n), ``wrench`` (m,).

    ``radii`` (n,) must already include :data:`RADIUS_MARGIN`. Returns the KKT forces when the
    wrench is reachable; otherwise ``reachable`` is False (certificate or iteration cap) and the
    forces are the last iterate's (feasible, not matching the wrench)."""
    m, cols = matrix.shape
    n = cols // 3
    blocks = matrix.reshape(m, n, 3)
    lam = np.zeros(m) if start is None else np.array(start, dtype=np.float64)
    if start is None or not np.all(np.isfinite(lam)):
        lam = np.linalg.solve(matrix @ matrix.T, wrench)
    scale_u = max(1.0, float(np.linalg.norm(wrench)))
    eye = np.eye(3)

    def evaluate(lam_: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float]:
        v = (lam_ @ matrix).reshape(n, 3)
        forces, norms, active = project_to_balls(v, radii)
        residual = wrench - matrix @ forces.ravel()
        # dual value g = u.lam - sum h(v): h = |v|^2/2 inside, T |v| - T^2/2 on the ball
        h = np.where(active, radii * norms - 0.5 * radii**2, 0.5 * norms**2)
        return forces, norms, active, residual, float(wrench @ lam_ - h.sum())

    forces, norms, active, residual, value = evaluate(lam)
    for iteration in range(1, max_iterations + 1):
        if np.linalg.norm(residual) <= RESIDUAL_TOLERANCE * scale_u:
            return _Solve(forces, lam, True, iteration - 1)
        if float(wrench @ lam) > float(radii @ norms) * (1.0 + 1e-12):
            return _Solve(forces, lam, False, iteration - 1)  # u outside R: certificate
        # generalised Hessian H = sum W_i J_i W_i^T
        jac = np.broadcast_to(eye, (n, 3, 3)).copy()
        if np.any(active):
            unit = (lam @ matrix).reshape(n, 3)[active] / norms[active, None]
            ratio = (radii[active] / norms[active])[:, None, None]
            jac[active] = ratio * (eye - unit[:, :, None] * unit[:, None, :])
        weighted = np.einsum("knj,nji->kni", blocks, jac).reshape(m, cols)
        hessian = weighted @ matrix.T
        hessian[np.diag_indices(m)] += 1e-14 * np.trace(hessian) + 1e-300
        try:
            direction = np.linalg.solve(hessian, residual)
        except np.linalg.LinAlgError:
            direction = residual
        step, slope = 1.0, float(residual @ direction)
        residual_norm = float(np.linalg.norm(residual))
        while True:  # backtracking: Armijo on the concave dual, or a smaller residual (near the
            # optimum g is flat to rounding and only the residual still tells progress)
            trial = lam + step * direction
            t_forces, t_norms, t_active, t_residual, t_value = evaluate(trial)
            if (
                t_value >= value + 1e-4 * step * slope
                or float(np.linalg.norm(t_residual)) < 0.5 * residual_norm
                or step < 1e-6
            ):
                break
            step *= 0.5
        if step < 1e-6 and t_value <= value:
            return _Solve(forces, lam, False, iteration)  # no progress: on or past the boundary
        lam, forces, norms, active, residual, value = (
            trial,
            t_forces,
            t_norms,
            t_active,
            t_residual,
            t_value,
        )
    reachable = bool(np.linalg.norm(residual) <= 1e3 * RESIDUAL_TOLERANCE * scale_u)
    return _Solve(forces, lam, reachable, max_iterations)


def _radii(limits: FloatArray) -> FloatArray:
    return np.maximum(np.asarray(limits, dtype=np.float64) * (1.0 - RADIUS_MARGIN), 0.0)


def allocate_limited(
    matrix: FloatArray,
    pseudo_inverse: FloatArray,
    limits: npt.ArrayLike,
    wrench: npt.ArrayLike,
    warm_start: FloatArray | None = None,
) -> LimitedResult:
    """Thrust-limited allocation of ``wrench`` (6,) with W = ``matrix`` (6, 3n), pinv(W), and
    limits T_i (n,) N; see the module docstring for the priority when it is not reachable."""
    u = np.asarray(wrench, dtype=np.float64)
    n = matrix.shape[1] // 3
    limits = np.asarray(limits, dtype=np.float64)
    fast = (pseudo_inverse @ u).reshape(n, 3)
    if np.all(np.einsum("ij,ij->i", fast, fast) <= limits**2):
        status = AllocationStatus.EXACT
        return LimitedResult(fast, u.copy(), _ZERO_WRENCH, status, 1.0, 0, _NO_MULTIPLIER)
    radii = _radii(limits)
    solve = solve_dual(matrix, radii, u, warm_start)
    iterations = solve.iterations
    if solve.reachable:
        return _result(matrix, solve, u, AllocationStatus.EXACT, 1.0, iterations)
    lateral, vertical, torque = np.zeros(6), np.zeros(6), np.zeros(6)
    lateral[0:2], vertical[2], torque[3:6] = u[0:2], u[2], u[3:6]
    for status, fixed, scaled in (
        (AllocationStatus.LATERAL_LIMITED, vertical + torque, lateral),
        (AllocationStatus.VERTICAL_LIMITED, torque, vertical),
        (AllocationStatus.TORQUE_LIMITED, np.zeros(6), torque),
    ):
        base = solve_dual(matrix, radii, fixed)  # cold: an unreachable solve's lambda diverged
        iterations += base.iterations
        if not base.reachable:
            continue
        low, best, high = 0.0, base, 1.0
        for _ in range(BISECTION_STEPS):
            mid = 0.5 * (low + high)
            trial = solve_dual(
                matrix, radii, fixed + mid * scaled, best.multiplier, BISECTION_ITERATIONS
            )
            iterations += trial.iterations
            if trial.reachable:
                low, best = mid, trial
            else:
                high = mid
        return _result(matrix, best, u, status, low, iterations)
    zero = _Solve(np.zeros((n, 3)), np.zeros(6), True, 0)  # unreachable only for a zero limit set
    return _result(matrix, zero, u, AllocationStatus.TORQUE_LIMITED, 0.0, iterations)


def _result(
    matrix: FloatArray,
    solve: _Solve,
    u: FloatArray,
    status: AllocationStatus,
    scale: float,
    iterations: int,
) -> LimitedResult:
    allocated = matrix @ solve.forces.ravel()
    return LimitedResult(
        solve.forces, allocated, u - allocated, status, scale, iterations, solve.multiplier
    )


def reachable_support(
    matrix: FloatArray, limits: npt.ArrayLike, direction: npt.ArrayLike
) -> float:
    """s_R(d) = max over reachable wrenches w of d^T w = sum T_i |W_i^T d| (for tests)."""
    d = np.asarray(direction, dtype=np.float64)
    v = (d @ matrix).reshape(-1, 3)
    return float(np.asarray(limits, dtype=np.float64) @ np.linalg.norm(v, axis=1))


__all__ = [
    "AllocationStatus",
    "BISECTION_STEPS",
    "LimitedResult",
    "MAX_ITERATIONS",
    "RESIDUAL_TOLERANCE",
    "allocate_limited",
    "project_to_balls",
    "reachable_support",
    "solve_dual",
]
