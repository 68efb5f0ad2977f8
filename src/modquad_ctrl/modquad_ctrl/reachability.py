"""How much of a wrench is reachable: the largest fraction s, with its certificate.

The wrenches modules with force bounds r_i (N) can produce form R = {A F : |F_i| <= r_i}
(A the m x 3n allocation rows, m <= 6, A_i its 3 columns of module i); R is convex, contains 0,
and has the support function h(lambda) = max_{w in R} lambda . w = sum r_i |A_i^T lambda|.
For a line of wrenches w(s) = fixed + s scaled, the largest reachable s is the SOCP

    s* = max s  s.t.  A F = fixed + s scaled,  |F_i| <= r_i,

whose dual is the minimum of the support function over a hyperplane (5 variables at most):

    s* = min { h(lambda) - lambda . fixed  :  lambda . scaled = 1 }.

Every lambda with lambda . scaled > 0 bounds it from above, U(lambda) =
(h(lambda) - lambda . fixed) / (lambda . scaled) >= s* (any reachable w(s) has
lambda . w(s) <= h(lambda)), and the forces F_i(lambda) = r_i A_i^T lambda / |A_i^T lambda| are
always within their limits. :func:`max_fraction` minimises U by a damped Newton method on the
hyperplane: h is smooth wherever no A_i^T lambda vanishes, which holds at the optimum of a
generic line, so it converges in a few steps; its gradient there, A F(lambda) - fixed along the
hyperplane, is the distance of the boundary point A F(lambda) from the line. The upper end is
certified by U; the lower end by an exact dual solve (:mod:`.dual_solver`) at a point just inside,
which :func:`largest_reachable_fraction` does (the reachability certificate a reference governor
scales a reference with). The bracket search by repeated dual solves that this replaced spent
most of its time on trials just inside or outside the boundary (where the dual solve needs its
iteration cap), and took an unconverged trial for an upper end.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

from .dual_solver import _DualProblem, _radii, MAX_ITERATIONS

FloatArray = npt.NDArray[np.float64]

#: Relative distance below the (certified) upper end at which the lower end is solved.
SEARCH_TOLERANCE = 1e-4
#: Bound on s* - s_delta of the first round of :func:`max_fraction` (delta sum r_i^2 / 2).
FRACTION_GAP = 0.01
#: Newton steps of :func:`max_fraction` (all rounds).
FRACTION_ITERATIONS = 60
#: Rounds of :func:`max_fraction` (delta cut 100-fold between them).
FRACTION_ROUNDS = 2
#: Below this a fraction counts as 0.
FRACTION_FLOOR = 1e-9
#: Newton iterations of the first try of :func:`furthest`, the whole line (a miss goes on to the
#: max fraction).
TRIAL_ITERATIONS = 15
#: Halvings of a kept fraction whose exact solve failed (an optimum short of convergence).
KEPT_RETRIES = 6
#: Relative gradient norm (of |fixed| + |scaled| + sum r_i) at which the Newton method stops.
GRADIENT_TOLERANCE = 1e-12


@dataclass(frozen=True, eq=False)
class MaxFraction:
    """The regularised max-fraction problem solved by :func:`max_fraction`.

    Attributes
    ----------
    value : U(certificate) >= s*, the certified upper bound.
    reached : s_delta, where the forces reach along the line: A F = fixed + s_delta scaled
        (to ``gap``); s_delta >= s* - :data:`FRACTION_GAP` when converged.
    multiplier : (m,) mu (mu . scaled = 1), the regularised optimum (a warm start).
    certificate : (m,) the multiplier whose U is ``value``: mu . w <= h(mu) for every reachable
        w, so no s above ``value`` is.
    forces : (n, 3) N, F(lambda), every |F_i| <= r_i.
    gap : |A F - fixed - reached scaled|, how far the forces' wrench is from the line.
    iterations : Newton steps.
    """

    value: float
    reached: float
    multiplier: FloatArray
    certificate: FloatArray
    forces: FloatArray
    gap: float
    iterations: int


def _regularised(
    problem: _DualProblem, mu: FloatArray, fixed: FloatArray, delta: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, float]:
    """(A_i^T mu (n, 3), F (n, 3), |A_i^T mu| (n,), r_i / max(|A_i^T mu|, delta r_i) (n,),
    A F - fixed, objective sum H_i(A_i^T mu) - fixed . mu) of :func:`max_fraction`;
    H_i(w) = |w|^2 / (2 delta) inside (|w| <= delta r_i), r_i |w| - delta r_i^2 / 2 on the ball.
    """
    radii = problem.radii
    w = (mu @ problem.matrix).reshape(problem.n, 3)
    squared = np.einsum("ij,ij->i", w, w)
    lengths = np.sqrt(squared)
    clipped = np.maximum(lengths, delta * radii)
    ratio = radii / clipped  # 1 / delta inside, r_i / |w| on the ball
    forces = w * ratio[:, None]
    terms = np.where(
        lengths > delta * radii,
        radii * lengths - 0.5 * delta * radii * radii,
        squared / (2 * delta),
    )
    residual = problem.matrix @ forces.ravel() - fixed
    return w, forces, lengths, ratio, residual, float(terms.sum() - fixed @ mu)


def _hessian(
    problem: _DualProblem, w: FloatArray, lengths: FloatArray, ratio: FloatArray, delta: float
) -> FloatArray:
    """Generalised Hessian (m, m) of the objective of :func:`_regularised`:
    sum ratio_i A_i A_i^T - sum_(on the ball) ratio_i (A_i e_i)(A_i e_i)^T, e_i = w_i / |w_i|.
    """
    on_ball = lengths > delta * problem.radii
    unit = w / np.maximum(lengths, 1e-300)[:, None]
    return problem.curvature(ratio, unit, np.where(on_ball, ratio, 0.0))


def max_fraction(
    problem: _DualProblem,
    fixed: FloatArray,
    scaled: FloatArray,
    starts: tuple[FloatArray | None, ...] = (),
    gap: float = FRACTION_GAP,
    tolerance: float = SEARCH_TOLERANCE,
    max_iterations: int = FRACTION_ITERATIONS,
    resolution: float = 0.0,
) -> MaxFraction:
    """The largest reachable s along fixed + s ``scaled`` (``scaled`` != 0), regularised.

    The problem is

        max s - delta/2 sum |F_i|^2  s.t.  A F = fixed + s scaled,  |F_i| <= r_i,

    delta = 2 ``gap`` / sum r_i^2, so its optimum s_delta is within ``gap`` of s* (in practice
    far closer: near s* the min-norm |F|^2 grows steeply). Its dual,

        min  sum H_i(A_i^T mu) - fixed . mu   s.t.  mu . scaled = 1

    (H_i the Huber function of :func:`_regularised`, the support term r_i |A_i^T mu| smoothed
    within delta r_i of 0), is C^1 and piecewise smooth, unlike the support function, which is
    not differentiable where a module's force is free (as it is for a whole line of modules);
    damped semi-smooth Newton steps on the hyperplane (a trust radius on the step, a monotone
    line search) converge, and the forces F_i = proj(A_i^T mu / delta) reach the line at the
    optimum (``reached``, certified by them). The upper end: U(mu) =
    (h(mu) - mu . fixed) / (mu . scaled) >= s* for every mu, evaluated at mu and at mu with the
    free modules snapped (:func:`_snapped`), which is tight at the optimum; while
    U - reached > max(``tolerance`` U, ``resolution``), delta is cut 100-fold and the Newton
    steps go on (at most
    :data:`FRACTION_ROUNDS` rounds). The Newton steps stop early once U <= 0 (no s >= 0 of the
    line is reachable). ``starts``: candidate multipliers (m,) (each scaled onto the hyperplane),
    tried with scaled / |scaled|^2; the one of the lowest objective is the start.
    """
    radii, m = problem.radii, problem.m
    along = float(scaled @ scaled)
    delta = 2.0 * gap / max(float(radii @ radii), 1e-300)
    scale = math.sqrt(float(fixed @ fixed)) + math.sqrt(along) + float(radii.sum())
    basis = np.linalg.svd(scaled[None, :])[2][1:].T  # (m, m - 1), the hyperplane's directions
    mu = scaled / along
    evaluated = _regularised(problem, mu, fixed, delta)
    for start in starts:
        if start is None or not np.all(np.isfinite(start)) or not float(start @ scaled) > 0.0:
            continue
        candidate = start / float(start @ scaled)
        tried = _regularised(problem, candidate, fixed, delta)
        if tried[5] < evaluated[5]:
            mu, evaluated = candidate, tried
    iterations = 0
    # trust radius on |mu step|: far from the optimum every module is on its ball, the objective
    # is nearly the (piecewise linear) support function and a Newton step overshoots wildly
    radius = math.sqrt(float(mu @ mu))
    for _ in range(FRACTION_ROUNDS):
        w, forces, lengths, ratio, residual, value = evaluated
        gradient = basis.T @ residual
        gradient_norm = math.sqrt(float(gradient @ gradient))
        while m > 1 and iterations < max_iterations and gradient_norm > GRADIENT_TOLERANCE * scale:
            reduced = basis.T @ _hessian(problem, w, lengths, ratio, delta) @ basis
            reduced.flat[::m] += 1e-14 * float(np.trace(reduced)) + 1e-300
            try:
                step_direction = np.linalg.solve(reduced, gradient)
            except np.linalg.LinAlgError:
                step_direction = gradient
            direction = -(basis @ step_direction)
            length = math.sqrt(float(direction @ direction))
            capped = length > radius
            step = radius / length if capped else 1.0
            slope = -float(gradient @ step_direction)
            flat = 1e-13 * (abs(value) + scale * radius)  # rounding of the objective
            while True:  # Armijo, or (where the objective is flat to rounding) a smaller gradient
                trial = mu + step * direction
                t_evaluated = _regularised(problem, trial, fixed, delta)
                t_gradient = basis.T @ t_evaluated[4]
                t_norm = math.sqrt(float(t_gradient @ t_gradient))
                t_value = t_evaluated[5]
                if t_value <= value + 1e-4 * step * slope or (
                    t_value <= value + flat and t_norm < 0.5 * gradient_norm
                ):
                    break
                step *= 0.5
                if step * length < 1e-12 * radius:
                    break
            iterations += 1
            if step * length < 1e-12 * radius:
                break  # no progress left to rounding
            # a full capped step that was taken: the model holds further out, widen fast
            grown = 4.0 if capped and step == radius / length else 2.0
            radius = max(grown * step * length, 1e-3 * radius)
            mu, gradient, gradient_norm = trial, t_gradient, t_norm
            w, forces, lengths, ratio, residual, value = t_evaluated
            if (float(radii @ lengths) - float(mu @ fixed)) / float(mu @ scaled) <= 0.0:
                break  # certified: no s >= 0 of the line is reachable
        reached = float(residual @ scaled) / along  # A F - fixed = reached scaled + miss
        certified, certificate = _snapped(problem, mu, w, lengths > delta * radii, fixed, scaled)
        plain = _upper_bound(problem, mu, fixed, scaled)
        if plain <= certified:
            certified, certificate = plain, mu
        if certified - reached <= max(tolerance * abs(certified), resolution, FRACTION_FLOOR):
            break
        delta *= 0.01
        evaluated = _regularised(problem, mu, fixed, delta)
    miss = residual - reached * scaled
    return MaxFraction(
        certified, reached, mu, certificate, forces, math.sqrt(float(miss @ miss)), iterations
    )


def _upper_bound(
    problem: _DualProblem, mu: FloatArray, fixed: FloatArray, scaled: FloatArray
) -> float:
    """U(mu) = (h(mu) - mu . fixed) / (mu . scaled) (inf unless mu . scaled > 0)."""
    along = float(mu @ scaled)
    if not along > 0.0:
        return math.inf
    return (problem.support(mu) - float(mu @ fixed)) / along


def _snapped(
    problem: _DualProblem,
    mu: FloatArray,
    v: FloatArray,
    active: npt.NDArray[np.bool_],
    fixed: FloatArray,
    scaled: FloatArray,
) -> tuple[float, FloatArray]:
    """(U, its multiplier): the least U at mu projected onto the common null space of the A_i^T
    of the free (inside) modules -- all of them, then the freest half, quarter, ... (by
    |A_i^T mu| / (delta r_i)): at the optimum of the unregularised problem every free module has
    A_i^T mu* = 0, so this removes the O(delta) looseness of U(mu) (a whole line of free modules
    otherwise costs ~delta sum r_i^2). (inf, mu) when none of them has a common null space.
    """
    inside = np.flatnonzero(~active)
    best, certificate = math.inf, mu
    if inside.size == 0:
        return best, certificate
    freedom = np.einsum("ij,ij->i", v[inside], v[inside]) / problem.radii[inside] ** 2
    inside = inside[np.argsort(freedom)]
    count = inside.size
    while count >= 1:
        chosen = inside[:count]
        rows = problem.blocks[:, chosen].transpose(1, 2, 0).reshape(-1, problem.m)  # A_i^T
        _, sigma, vt = np.linalg.svd(rows)
        rank = int(np.count_nonzero(sigma > 1e-9 * sigma[0])) if sigma.size else 0
        if rank < problem.m:
            null = vt[rank:]
            snapped = null.T @ (null @ mu)
            bound = _upper_bound(problem, snapped, fixed, scaled)
            if bound < best:
                best, certificate = bound, snapped
        count //= 2
    return best, certificate


@dataclass(frozen=True, eq=False)
class ReachableFraction:
    """The reachability certificate of a line of wrenches w(s) = fixed + s scaled, s in [0, 1].

    Attributes
    ----------
    fraction : s_lo: w(s_lo) is reachable -- ``forces`` produce it exactly within the limits;
        with ``fixed`` reachable, every s in [0, s_lo] is then reachable too (convexity).
        0 and ``reachable`` False when no s in [0, 1] was found reachable.
    upper_bound : s_hi >= s*: no s > s_hi is reachable; ``multiplier`` proves it (1 when the
        whole line is reachable).
    reachable : whether w(fraction) is reachable (``forces`` valid).
    forces : (n, 3) N, min sum |F_i|^2 forces producing w(s_lo), structure frame.
    multiplier : (m,) lambda of the upper bound: lambda . w <= sum r_i |A_i^T lambda| for every
        reachable w (None when the bound is the cap s <= 1).
    iterations : Newton steps spent.
    """

    fraction: float
    upper_bound: float
    reachable: bool
    forces: FloatArray
    multiplier: FloatArray | None
    iterations: int


def largest_reachable_fraction(
    matrix: npt.ArrayLike,
    limits: npt.ArrayLike,
    fixed: npt.ArrayLike,
    scaled: npt.ArrayLike,
    tolerance: float = SEARCH_TOLERANCE,
) -> ReachableFraction:
    """The largest s in [0, 1] with ``fixed`` + s ``scaled`` reachable, bracketed and certified:
    s_lo = s_hi (1 - ``tolerance``) unless the whole line is reachable (s_lo = s_hi = 1).

    Parameters
    ----------
    matrix : (m, 3n) allocation rows (W, m = 6, or some rows of it).
    limits : (n,) N, force-norm bound T_i of each module.
    fixed, scaled : (m,) wrenches [N; N m], structure frame (e.g. a governor's feedback and
        feed-forward parts).
    tolerance : relative width of the bracket.
    """
    w = np.asarray(matrix, dtype=np.float64)
    problem = _DualProblem(w, _radii(np.asarray(limits, dtype=np.float64)))
    return certify_fraction(
        problem,
        np.asarray(fixed, dtype=np.float64),
        np.asarray(scaled, dtype=np.float64),
        tolerance,
    )


def certify_fraction(
    problem: _DualProblem,
    fixed: FloatArray,
    scaled: FloatArray,
    tolerance: float = SEARCH_TOLERANCE,
    start: FloatArray | None = None,
) -> ReachableFraction:
    """:func:`largest_reachable_fraction` on a prepared problem (``start`` warm-starts mu)."""
    end = furthest(problem, fixed, scaled, tolerance, (start,))
    forces = end.forces if end.forces is not None else np.zeros((problem.n, 3))
    return ReachableFraction(
        end.fraction, end.bound, end.forces is not None, forces, end.certificate, end.iterations
    )


@dataclass(frozen=True, eq=False)
class Furthest:
    """How far a line reaches (:func:`furthest`).

    Attributes
    ----------
    fraction : the kept s (0 when nothing above 0 solved).
    bound : min(1, certified upper end).
    forces : (n, 3) exact forces at fixed + s scaled, None when nothing above s = 0 solved.
    multiplier : the max-fraction mu (a warm start), None when the whole line solved at once.
    certificate : the multiplier of ``bound`` (None when the bound is the cap 1).
    exact_multiplier : lambda of the exact dual solve that gave ``forces`` (None otherwise).
    iterations : Newton steps spent.
    """

    fraction: float
    bound: float
    forces: FloatArray | None
    multiplier: FloatArray | None
    certificate: FloatArray | None
    exact_multiplier: FloatArray | None
    iterations: int


def furthest(
    problem: _DualProblem,
    fixed: FloatArray,
    scaled: FloatArray,
    backoff: float,
    starts: tuple[FloatArray | None, ...] = (),
    exact_start: FloatArray | None = None,
    resolution: float = 0.0,
) -> Furthest:
    """The kept point of a line fixed + s ``scaled``, s in [0, 1]: s = 1 when that end is
    reachable (one exact dual solve first); none when the line is reachable only beyond s = 1;
    else s = (1 - ``backoff``) s_delta of
    :func:`max_fraction` with the exact forces there -- the regularised optimum's own when
    ``backoff`` is 0 (within the limits, on the line to 1e-9), else the min-norm forces of an
    exact dual solve, halved towards 0 while that fails (an optimum short of convergence).
    ``starts``: warm starts of :func:`max_fraction`; ``exact_start``: of the exact dual solves
    (e.g. the last cycle's :attr:`Furthest.exact_multiplier`); ``resolution``: the absolute
    width of s at which :func:`max_fraction` may stop short of its relative tolerance.
    """
    if float(scaled @ scaled) == 0.0:
        solve = problem.solve(fixed, exact_start, MAX_ITERATIONS)
        forces = solve.forces if solve.reachable else None
        return Furthest(1.0, 1.0, forces, None, None, solve.multiplier, solve.iterations)
    solve = problem.solve(fixed + scaled, exact_start, TRIAL_ITERATIONS)  # the whole line first
    iterations = solve.iterations
    if solve.reachable:
        return Furthest(1.0, 1.0, solve.forces, None, None, solve.multiplier, iterations)
    top = max_fraction(problem, fixed, scaled, (*starts, solve.multiplier), resolution=resolution)
    iterations += top.iterations
    if top.value > 1.0:
        solve = problem.solve(fixed + scaled, solve.multiplier, MAX_ITERATIONS)
        iterations += solve.iterations
        if solve.reachable:
            return Furthest(
                1.0, 1.0, solve.forces, top.multiplier, None, solve.multiplier, iterations
            )
        if top.reached >= 1.0:
            # the forces reach the line only beyond its end and its end is not reachable: the
            # reachable part of the line lies past s = 1 (its start is out of reach too)
            return Furthest(0.0, 1.0, None, top.multiplier, None, None, iterations)
    bound = min(top.value, 1.0)
    certificate = top.certificate if top.value <= 1.0 else None
    fraction = (1.0 - backoff) * min(top.reached, bound)
    scale = math.sqrt(float(fixed @ fixed)) + math.sqrt(float(scaled @ scaled))
    if backoff == 0.0 and top.gap <= 1e-9 * scale and fraction >= 0.0:
        # the regularised optimum's forces: within the limits, on the line to ``gap``
        return Furthest(fraction, bound, top.forces, top.multiplier, certificate, None, iterations)
    if backoff == 0.0:
        fraction *= 1.0 - SEARCH_TOLERANCE
    for _ in range(KEPT_RETRIES):
        if not fraction > FRACTION_FLOOR:
            break
        solve = problem.solve(fixed + fraction * scaled, exact_start, MAX_ITERATIONS)
        iterations += solve.iterations
        if solve.reachable:
            return Furthest(
                fraction,
                bound,
                solve.forces,
                top.multiplier,
                certificate,
                solve.multiplier,
                iterations,
            )
        fraction *= 0.5
    return Furthest(0.0, bound, None, top.multiplier, certificate, None, iterations)


__all__ = [
    "FRACTION_FLOOR",
    "FRACTION_GAP",
    "Furthest",
    "FRACTION_ITERATIONS",
    "MaxFraction",
    "ReachableFraction",
    "SEARCH_TOLERANCE",
    "certify_fraction",
    "furthest",
    "largest_reachable_fraction",
    "max_fraction",
]
