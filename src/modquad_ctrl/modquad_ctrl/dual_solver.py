"""The exact dual solver of the thrust-limited problem: min sum |F_i|^2 s.t. W F = u, |F_i| <= T_i.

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
(the dual is unbounded along it); the iteration checks it every step. :mod:`.reachability`
brackets the largest reachable fraction of a line of wrenches with it, and :mod:`.priority`
decides what an unreachable demand keeps (its ``allocate_limited`` is the method
:class:`~.thrust_limited.ThrustLimitedAllocator` runs).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Relative tolerance of the dual residual |u - W F| / max(1, |u|) (the KKT point).
RESIDUAL_TOLERANCE = 1e-12
#: Newton iterations before a wrench is declared (numerically) unreachable.
MAX_ITERATIONS = 60
#: Radii shrink by this relative margin so rounding never puts |F_i| above T_i.
RADIUS_MARGIN = 4e-16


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

    def hessian(
        self, v: FloatArray, norms: FloatArray, active: npt.NDArray[np.bool_]
    ) -> FloatArray:
        """Generalised Hessian (m, m) of the dual at W_i^T lambda = ``v`` (n, 3) (``norms`` (n,),
        ``active`` (n,) |v_i| > T_i): sum W_i J_i W_i^T, J_i = I inside and c (I - e e^T),
        c = T_i/|v_i|, on the ball (:meth:`curvature`).
        """
        if not active.any():
            return self.gram.sum(axis=0).reshape(self.m, self.m)
        ratio = np.where(active, self.radii / np.where(active, norms, 1.0), 1.0)
        return self.curvature(
            ratio, v / np.maximum(norms, 1e-300)[:, None], np.where(active, ratio, 0.0)
        )

    def curvature(self, weights: FloatArray, unit: FloatArray, rank_one: FloatArray) -> FloatArray:
        """sum_i w_i W_i W_i^T - sum_i c_i (W_i e_i)(W_i e_i)^T (m, m) for ``weights`` w (n,),
        unit vectors e (n, 3) and ``rank_one`` c (n,) (0 where a module has no rank-one term).
        """
        m = self.m
        pushed = np.einsum("kni,ni->nk", self.blocks, unit)
        return (weights @ self.gram).reshape(m, m) - (pushed.T * rank_one) @ pushed

    def evaluate(
        self, lam: FloatArray, wrench: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, npt.NDArray[np.bool_], FloatArray, float]:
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
        v, forces, norms, active, residual, value = self.evaluate(lam, wrench)
        residual_norm = math.sqrt(float(residual @ residual))
        for iteration in range(1, max_iterations + 1):
            if residual_norm <= tolerance:
                return _Solve(forces, lam, True, iteration - 1)
            if float(wrench @ lam) > float(radii @ norms) * (1.0 + 1e-12):
                return _Solve(forces, lam, False, iteration - 1)  # u outside R: certificate
            hessian = self.hessian(v, norms, active)
            hessian.flat[:: m + 1] += 1e-14 * float(hessian.trace()) + 1e-300
            try:
                direction = np.linalg.solve(hessian, residual)
            except np.linalg.LinAlgError:
                direction = residual
            step, slope = 1.0, float(residual @ direction)
            while True:  # backtracking: Armijo on the concave dual, or a smaller residual (near
                # the optimum g is flat to rounding and only the residual still tells progress)
                trial = lam + step * direction
                evaluated = self.evaluate(trial, wrench)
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


def _radii(limits: FloatArray) -> FloatArray:
    return np.maximum(np.asarray(limits, dtype=np.float64) * (1.0 - RADIUS_MARGIN), 0.0)


def reachable_support(
    matrix: FloatArray, limits: npt.ArrayLike, direction: npt.ArrayLike
) -> float:
    """s_R(d) = max over reachable wrenches w of d^T w = sum T_i |W_i^T d| (for tests)."""
    d = np.asarray(direction, dtype=np.float64)
    v = (d @ matrix).reshape(-1, 3)
    return float(np.asarray(limits, dtype=np.float64) @ np.linalg.norm(v, axis=1))


__all__ = [
    "MAX_ITERATIONS",
    "RESIDUAL_TOLERANCE",
    "project_to_balls",
    "reachable_support",
    "solve_dual",
]
