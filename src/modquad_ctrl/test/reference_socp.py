"""Reference solution of the max-fraction problem of :mod:`modquad_ctrl.thrust_limited`, by a
general SOCP solver (a test helper, shared with ``benchmarks/bench_allocation.py``).

The prioritised allocation of :mod:`.limited` keeps the largest fraction s of a priority group:

    max s  s.t.  W F = fixed + s scaled,  |F_i| <= r_i (i = 1..n),  s <= 1

(W (6, 3n) the allocation matrix, F (3n,) the module forces N in the structure frame). This
module solves it with clarabel (interior point; a test and benchmark dependency, not one of the
controller, hence this module lives with the tests) as the independent reference of the tests
and the candidate of the allocation benchmark.
"""

from __future__ import annotations

import clarabel
import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from modquad_ctrl.allocation import AllocationError


def max_fraction_socp(
    matrix: npt.ArrayLike,
    radii: npt.ArrayLike,
    fixed: npt.ArrayLike,
    scaled: npt.ArrayLike,
    tolerance: float | None = None,
    cap: float | None = 1.0,
) -> float:
    """The max s in [.., cap] with W F = fixed + s scaled and |F_i| <= radii_i (clarabel).

    Parameters
    ----------
    matrix : (m, 3n) W or some rows of it (the levels of :mod:`modquad_ctrl.priority`).
    radii : (n,) N, the force-norm bound of each module.
    fixed, scaled : (m,) [N; N m] wrenches, structure frame.
    tolerance : clarabel's gap and feasibility tolerances (None: its defaults, the fastest).
    cap : upper bound of s (None: none).

    Returns -inf when the line misses the reachable set (clarabel: primal infeasible). Raises
    AllocationError when clarabel neither solves nor almost solves the problem (AlmostSolved:
    the same point at clarabel's reduced tolerances) nor proves it infeasible.
    """
    w = np.asarray(matrix, dtype=np.float64)
    m, n = w.shape[0], w.shape[1] // 3
    cols = 3 * n + 1  # F, then s
    scaled = np.asarray(scaled, dtype=np.float64)
    equality = sp.hstack([sp.csc_matrix(w), sp.csc_matrix(-scaled[:, None])])
    # cone i: (r_i, F_i) in the second-order cone of R^4, written r_i - 0 >= |0 - (-F_i)|
    rows = np.arange(4 * n).reshape(n, 4)[:, 1:].ravel()
    cone = sp.csc_matrix((-np.ones(3 * n), (rows, np.arange(3 * n))), shape=(4 * n, cols))
    capped = cap is not None
    cap_row = sp.csc_matrix(([1.0], ([0], [cols - 1])), shape=(1, cols))
    b = np.concatenate(
        [np.asarray(fixed, dtype=np.float64), np.zeros(4 * n), [cap] if capped else []]
    )
    b[m : m + 4 * n : 4] = np.asarray(radii, dtype=np.float64)
    q = np.zeros(cols)
    q[-1] = -1.0  # maximise s
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    if tolerance is not None:
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = tolerance
    cones = [clarabel.ZeroConeT(m)] + [clarabel.SecondOrderConeT(4)] * n
    blocks = [equality, cone]
    if capped:
        cones.append(clarabel.NonnegativeConeT(1))
        blocks.append(cap_row)
    solution = clarabel.DefaultSolver(
        sp.csc_matrix((cols, cols)),
        q,
        sp.vstack(blocks).tocsc(),
        b,
        cones,
        settings,
    ).solve()
    if solution.status in (
        clarabel.SolverStatus.PrimalInfeasible,
        clarabel.SolverStatus.AlmostPrimalInfeasible,
    ):
        return -np.inf
    if solution.status not in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved):
        raise AllocationError(f"clarabel did not solve the max-fraction SOCP: {solution.status}")
    return float(solution.x[-1])


def min_norm_socp(
    matrix: npt.ArrayLike,
    radii: npt.ArrayLike,
    target: npt.ArrayLike,
    tolerance: float | None = None,
) -> tuple[np.ndarray | None, str]:
    """(forces (n, 3) or None, clarabel status) of min sum |F_i|^2 s.t. A F = target,
    |F_i| <= radii_i (clarabel); A (m, 3n) is W or some rows of it.

    None when clarabel does not (almost) solve it; the status names why (e.g. PrimalInfeasible:
    ``target`` is out of reach).
    """
    w = np.asarray(matrix, dtype=np.float64)
    m, n = w.shape[0], w.shape[1] // 3
    rows = np.arange(4 * n).reshape(n, 4)[:, 1:].ravel()
    cone = sp.csc_matrix((-np.ones(3 * n), (rows, np.arange(3 * n))), shape=(4 * n, 3 * n))
    b = np.concatenate([np.asarray(target, dtype=np.float64), np.zeros(4 * n)])
    b[m::4] = np.asarray(radii, dtype=np.float64)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    if tolerance is not None:
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = tolerance
    solution = clarabel.DefaultSolver(
        sp.identity(3 * n, format="csc"),
        np.zeros(3 * n),
        sp.vstack([sp.csc_matrix(w), cone]).tocsc(),
        b,
        [clarabel.ZeroConeT(m)] + [clarabel.SecondOrderConeT(4)] * n,
        settings,
    ).solve()
    ok = solution.status in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)
    return (np.array(solution.x).reshape(n, 3) if ok else None), str(solution.status)
