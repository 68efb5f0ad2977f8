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
force (structure x, y) -- each as the largest reachable fraction of its demand (to
:data:`FRACTION_TOLERANCE` below it, certified), found by :func:`_largest_fraction`:

* u(s) = (s f_xy, f_z, tau): if u(0) is reachable, the largest s in [0, 1] (lateral_limited);
* else (0, 0, k f_z, tau): the largest k in [0, 1] -- the weight is not carried, the attitude is
  kept and the structure descends level (vertical_limited);
* else (0, 0, 0, r tau): the largest r in [0, 1] (torque_limited).

The wrench error u - W F is reported with the status. The fraction search brackets s* between
a trial that solved (the min-norm forces there, W F exact, limits kept) and the support function
at the multipliers met, U(lambda) = (s_R(lambda) - lambda.fixed) / (lambda.scaled) >= s* (the
certificate above): 2-3 times fewer Newton iterations than the bisection it replaced (kept as
``fraction_method="bisection"`` and as the fallback), compared in ``bench_allocation.py``.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from .allocation import (
    AllocationError,
    AllocationResult,
    AllocationStatus,
    check_wrench,
    MinNormAllocator,
    NO_MULTIPLIER,
    ZERO_WRENCH,
)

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
#: The kept fraction is certified to be at most this far below the largest reachable one.
FRACTION_TOLERANCE = 3e-5
#: Trials of :func:`_largest_fraction` before it falls back to bisection.
FRACTION_TRIALS = 40
#: How the largest fraction is found: a bracket certified by the support function (default) or
#: plain bisection (the reference of the benchmark).
FRACTION_METHODS = ("bracket", "bisection")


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


class _DualProblem:
    """Per-call data of the dual iteration for one W (m, 3n) and radii (n,) (margin included):
    the 3-column blocks W_i and their Gram blocks W_i W_i^T, so a Hessian is one (n,) x (n, m^2)
    product and a rank-one update per saturated module.
    """

    def __init__(self, matrix: FloatArray, radii: FloatArray) -> None:
        self.matrix, self.radii = matrix, radii
        self.m, cols = matrix.shape
        self.n = cols // 3
        self.blocks = matrix.reshape(self.m, self.n, 3)
        self.gram = np.einsum("kni,lni->nkl", self.blocks, self.blocks).reshape(self.n, -1)
        self.half_squared = 0.5 * radii * radii

    def support(self, direction: FloatArray) -> float:
        """s_R(d) = sum T_i |W_i^T d| of the radii."""
        v = (direction @ self.matrix).reshape(self.n, 3)
        return float(self.radii @ np.sqrt(np.einsum("ij,ij->i", v, v)))

    def _evaluate(
        self, lam: FloatArray, wrench: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, float]:
        """(W_i^T lambda (n, 3), forces (n, 3), norms (n,), active (n,), residual (m,), g)."""
        radii = self.radii
        v = (lam @ self.matrix).reshape(self.n, 3)
        squared = np.einsum("ij,ij->i", v, v)
        norms = np.sqrt(squared)
        active = norms > radii
        # dual value g = u.lam - sum h(v): h = |v|^2/2 inside, T |v| - T^2/2 on the ball
        if active.any():
            ratio = np.where(active, radii / np.where(active, norms, 1.0), 1.0)
            forces = v * ratio[:, None]
            h = np.where(active, radii * norms - self.half_squared, 0.5 * squared)
        else:
            forces, h = v, 0.5 * squared
        residual = wrench - self.matrix @ forces.ravel()
        return v, forces, norms, active, residual, float(wrench @ lam) - float(h.sum())

    def solve(
        self,
        wrench: FloatArray,
        start: FloatArray | None = None,
        max_iterations: int = MAX_ITERATIONS,
    ) -> _Solve:
        """Semi-smooth Newton on the dual (module docstring), see :func:`solve_dual`."""
        matrix, radii, m = self.matrix, self.radii, self.m
        lam = np.zeros(m) if start is None else np.array(start, dtype=np.float64)
        if start is None or not np.all(np.isfinite(lam)):
            lam = np.linalg.solve(matrix @ matrix.T, wrench)
        scale_u = max(1.0, math.sqrt(float(wrench @ wrench)))
        tolerance = RESIDUAL_TOLERANCE * scale_u
        v, forces, norms, active, residual, value = self._evaluate(lam, wrench)
        residual_norm = math.sqrt(float(residual @ residual))
        for iteration in range(1, max_iterations + 1):
            if residual_norm <= tolerance:
                return _Solve(forces, lam, True, iteration - 1)
            if float(wrench @ lam) > float(radii @ norms) * (1.0 + 1e-12):
                return _Solve(forces, lam, False, iteration - 1)  # u outside R: certificate
            # generalised Hessian H = sum W_i J_i W_i^T, J_i = I inside and
            # c (I - e e^T), c = T_i/|v_i|, on the ball: sum w_i W_i W_i^T - sum c (W_i e)(W_i e)^T
            if active.any():
                ratio = radii[active] / norms[active]
                weights = np.ones(self.n)
                weights[active] = ratio
                unit = v[active] / norms[active, None]
                pushed = np.einsum("kni,ni->nk", self.blocks[:, active], unit)
                hessian = (weights @ self.gram).reshape(m, m) - (pushed.T * ratio) @ pushed
            else:
                hessian = self.gram.sum(axis=0).reshape(m, m)
            hessian.flat[:: m + 1] += 1e-14 * float(hessian.trace()) + 1e-300
            try:
                direction = np.linalg.solve(hessian, residual)
            except np.linalg.LinAlgError:
                direction = residual
            step, slope = 1.0, float(residual @ direction)
            while True:  # backtracking: Armijo on the concave dual, or a smaller residual (near
                # the optimum g is flat to rounding and only the residual still tells progress)
                trial = lam + step * direction
                evaluated = self._evaluate(trial, wrench)
                t_residual, t_value = evaluated[4], evaluated[5]
                t_norm = math.sqrt(float(t_residual @ t_residual))
                if (
                    t_value >= value + 1e-4 * step * slope
                    or t_norm < 0.5 * residual_norm
                    or step < 1e-6
                ):
                    break
                step *= 0.5
            if step < 1e-6 and t_value <= value:
                return _Solve(forces, lam, False, iteration)  # no progress: on or past it
            lam, residual_norm = trial, t_norm
            v, forces, norms, active, residual, value = evaluated
        reachable = bool(residual_norm <= 1e3 * tolerance)
        return _Solve(forces, lam, reachable, max_iterations)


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
    forces are the last iterate's (feasible, not matching the wrench).
    """
    radii = np.asarray(radii, dtype=np.float64)
    wrench = np.asarray(wrench, dtype=np.float64)
    return _DualProblem(matrix, radii).solve(wrench, start, max_iterations)


def _largest_fraction(
    problem: _DualProblem, fixed: FloatArray, scaled: FloatArray, base: _Solve
) -> tuple[_Solve, float, int] | None:
    """(min-norm solve at s, s, iterations) with s within :data:`FRACTION_TOLERANCE` below the
    largest s* such that fixed + s scaled is reachable (``fixed`` must be; ``base`` its solve);
    None if the search ran out of trials.

    A bracket lo <= s* <= up, tightened from both sides: lo by a trial that solved (exact W F,
    limits kept), up by the support function at every multiplier lambda met, s* <= U(lambda) =
    (s_R(lambda) - lambda.fixed) / (lambda.scaled) when lambda.scaled > 0 (any reachable
    fixed + s scaled has lambda.(fixed + s scaled) <= s_R(lambda)). Near s* the multiplier turns
    to the boundary normal and U to s*, so trials are placed near up, backing off after a miss.
    """
    low, best, iterations = 0.0, base, 0

    def bound(multiplier: FloatArray) -> float:
        along = float(multiplier @ scaled)
        if along <= 0.0:
            return 1.0
        return (problem.support(multiplier) - float(multiplier @ fixed)) / along

    high = min(1.0, bound(base.multiplier))
    reach = 0.9  # where in [low, high] the next trial goes: nearer high after a hit
    for _ in range(FRACTION_TRIALS):
        if high - low <= FRACTION_TOLERANCE:
            return best, low, iterations
        trial_fraction = min(
            max(low + reach * (high - low), low + 0.5 * FRACTION_TOLERANCE),
            high - 0.25 * FRACTION_TOLERANCE,
        )
        trial = problem.solve(
            fixed + trial_fraction * scaled, best.multiplier, BISECTION_ITERATIONS
        )
        iterations += trial.iterations
        if trial.reachable:
            low, best = trial_fraction, trial
            reach = 0.5 * (1.0 + reach)
        else:
            high = trial_fraction
            reach *= 0.5
        high = min(high, max(low, bound(trial.multiplier)))
    return None


def _bisect_fraction(
    problem: _DualProblem, fixed: FloatArray, scaled: FloatArray, base: _Solve
) -> tuple[_Solve, float, int]:
    """The same by bisection on s (2^-BISECTION_STEPS; the fallback of
    :func:`_largest_fraction`, and what the benchmark compares it with).
    """
    low, best, high, iterations = 0.0, base, 1.0, 0
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (low + high)
        trial = problem.solve(fixed + mid * scaled, best.multiplier, BISECTION_ITERATIONS)
        iterations += trial.iterations
        if trial.reachable:
            low, best = mid, trial
        else:
            high = mid
    return best, low, iterations


def _radii(limits: FloatArray) -> FloatArray:
    return np.maximum(np.asarray(limits, dtype=np.float64) * (1.0 - RADIUS_MARGIN), 0.0)


def allocate_limited(
    matrix: FloatArray,
    pseudo_inverse: FloatArray,
    limits: npt.ArrayLike,
    wrench: npt.ArrayLike,
    warm_start: FloatArray | None = None,
    fraction_method: str = "bracket",
) -> AllocationResult:
    """Thrust-limited allocation of ``wrench`` (6,) with W = ``matrix`` (6, 3n), pinv(W), and
    limits T_i (n,) N; see the module docstring for the priority when it is not reachable.
    ``fraction_method``: one of :data:`FRACTION_METHODS` (bisection is kept for comparison).
    """
    if fraction_method not in FRACTION_METHODS:
        raise ValueError(f"fraction_method must be one of {FRACTION_METHODS}")
    u = np.asarray(wrench, dtype=np.float64)
    n = matrix.shape[1] // 3
    limits = np.asarray(limits, dtype=np.float64)
    fast = (pseudo_inverse @ u).reshape(n, 3)
    if np.all(np.einsum("ij,ij->i", fast, fast) <= limits**2):
        status = AllocationStatus.EXACT
        return AllocationResult(fast, u.copy(), ZERO_WRENCH, status, 1.0, 0, NO_MULTIPLIER)
    radii = _radii(limits)
    problem = _DualProblem(matrix, radii)
    solve = problem.solve(u, warm_start)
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
        base = problem.solve(fixed)  # cold: an unreachable solve's lambda diverged
        iterations += base.iterations
        if not base.reachable:
            continue
        found = None
        if fraction_method == "bracket":
            found = _largest_fraction(problem, fixed, scaled, base)
        if found is None:
            found = _bisect_fraction(problem, fixed, scaled, base)
        best, fraction, spent = found
        return _result(matrix, best, u, status, fraction, iterations + spent)
    zero = _Solve(np.zeros((n, 3)), np.zeros(6), True, 0)  # unreachable only for a zero limit set
    return _result(matrix, zero, u, AllocationStatus.TORQUE_LIMITED, 0.0, iterations)


def _result(
    matrix: FloatArray,
    solve: _Solve,
    u: FloatArray,
    status: AllocationStatus,
    scale: float,
    iterations: int,
) -> AllocationResult:
    allocated = matrix @ solve.forces.ravel()
    return AllocationResult(
        solve.forces, allocated, u - allocated, status, scale, iterations, solve.multiplier
    )


@dataclass(frozen=True, eq=False)
class ThrustLimitedAllocator(MinNormAllocator):
    """Thrust-limited allocation (``thrust_limited``): min sum |F_i|^2 with W F = u and
    |F_i| <= limits_i, or the prioritised closest reachable wrench (module docstring).
    """

    method: ClassVar[str] = "thrust_limited"
    bounded: ClassVar[bool] = True

    def allocate(
        self, wrench: npt.ArrayLike, limits: npt.ArrayLike, warm_start: FloatArray | None = None
    ) -> AllocationResult:
        """Module forces of minimum sum |F_i|^2 with W F = wrench and |F_i| <= limits_i (n,) N, or
        the prioritised closest reachable wrench (:func:`allocate_limited`).
        """
        u = check_wrench(wrench)
        t = np.asarray(limits, dtype=np.float64)
        if t.shape != (self.n,) or not np.all(np.isfinite(t)) or np.any(t < 0):
            raise AllocationError(f"limits must be {self.n} finite thrusts >= 0 N, got {t!r}")
        return allocate_limited(self.matrix, self.pseudo_inverse, t, u, warm_start)


def reachable_support(
    matrix: FloatArray, limits: npt.ArrayLike, direction: npt.ArrayLike
) -> float:
    """s_R(d) = max over reachable wrenches w of d^T w = sum T_i |W_i^T d| (for tests)."""
    d = np.asarray(direction, dtype=np.float64)
    v = (d @ matrix).reshape(-1, 3)
    return float(np.asarray(limits, dtype=np.float64) @ np.linalg.norm(v, axis=1))


__all__ = [
    "BISECTION_STEPS",
    "MAX_ITERATIONS",
    "RESIDUAL_TOLERANCE",
    "ThrustLimitedAllocator",
    "allocate_limited",
    "project_to_balls",
    "reachable_support",
    "solve_dual",
]
