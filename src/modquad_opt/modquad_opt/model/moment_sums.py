"""The ten raw moment sums of a layout's cells, their centring, and the hover margin from them.

The fitness (``fitness.py``) of a layout depends only on ten raw moment sums of the cells,

    unit weight:  sum x, sum y, sum x^2, sum y^2, sum xy           (cells, cells^2; actuated
                                                                    modules only)
    mass weight:  sum m x, sum m y, sum m x^2, sum m y^2, sum m xy  (kg cells, kg cells^2)

(the module inertias enter only through their layout-independent total). Every evaluation path
goes through this one stack: ``fitness.evaluate_cells`` builds the sums from cells in bulk, the
local searches update them by O(1) deltas per neighbour (:mod:`.layout_neighbourhoods`,
:mod:`.reconfigure`) and score them by ``fitness.fitness_from_raw_sums``; all of them centre the
sums about the mass centre with :func:`centred_moments` and decide collinearity exactly from the
integer unit-weight sums (:func:`collinear_from_integer_moments`). Unit-weight sums count only
actuated modules: a passive one (max_thrust 0) has no column in D_hat.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from modquad_common.geometry import GRAVITY

if TYPE_CHECKING:
    from .fitness import FitnessModel

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

#: Column order of the raw sums (see module docstring): unit weights, then mass weights.
SX, SY, SXX, SYY, SXY, MX, MY, MXX, MYY, MXY = range(10)
#: Number of raw sums per layout.
N_SUMS = 10


def raw_sums(
    cells: npt.ArrayLike, masses: npt.ArrayLike, actuated: npt.ArrayLike | None = None
) -> FloatArray:
    """The ten raw sums of layouts: cells (..., n, 2) -> (..., 10), in the column order above.

    ``masses`` (n,) kg per module; the unit-weight sums count only ``actuated`` modules ((n,)
    bool, None = all).
    """
    cells = np.asarray(cells)
    x = cells[..., 0].astype(np.float64)
    y = cells[..., 1].astype(np.float64)
    features = np.stack([x, y, x * x, y * y, x * y], axis=-2)  # (..., 5, n)
    masses = np.asarray(masses, dtype=np.float64)
    unit = np.ones(masses.shape[0]) if actuated is None else np.asarray(actuated, dtype=float)
    return np.concatenate([features @ unit, features @ masses], axis=-1)


def collinear_from_integer_moments(
    count: npt.ArrayLike,
    sx: npt.ArrayLike,
    sy: npt.ArrayLike,
    sxx: npt.ArrayLike,
    syy: npt.ArrayLike,
    sxy: npt.ArrayLike,
) -> npt.NDArray[np.bool_]:
    """Exact collinearity test from raw unit-weight moment sums of integer cells (arrays (P,)).

    With a = n Sxx - Sx^2, c = n Syy - Sy^2, b = n Sxy - Sx Sy (n^2 times the centred second
    moments, integers), the cells lie on one line iff that matrix is singular: a c == b^2
    (a c >= b^2 always). Fewer than 3 cells are collinear. While the products stay below 2^52
    the float a, b, c are those integers and the float determinant is within 4 eps (a c + b^2)
    of the exact one, so only rows below that bound (the collinear ones and any too close to
    tell) are decided in integer arithmetic (:func:`_singular_rows`).
    """
    n = np.atleast_1d(np.asarray(count, dtype=np.float64))
    x = np.atleast_1d(np.asarray(sx, dtype=np.float64))
    y = np.atleast_1d(np.asarray(sy, dtype=np.float64))
    sxx, syy, sxy = (np.atleast_1d(np.asarray(v, dtype=np.float64)) for v in (sxx, syy, sxy))
    n, x, y, sxx, syy, sxy = np.broadcast_arrays(n, x, y, sxx, syy, sxy)
    products = (n * np.abs(sxx), n * np.abs(syy), n * np.abs(sxy), x * x, y * y)
    if n.size and max(float(np.max(p)) for p in products) < 2.0**52:
        a = n * sxx - x * x
        b = n * sxy - x * y
        c = n * syy - y * y
        ac, bb = a * c, b * b
        near = np.flatnonzero(ac - bb <= 4.0 * np.finfo(np.float64).eps * (ac + bb))
    else:
        near = np.arange(n.size)
    collinear = n < 3
    if near.size:
        collinear[near] |= _singular_rows(
            n[near], x[near], y[near], sxx[near], syy[near], sxy[near]
        )
    return collinear


def _singular_rows(
    n: FloatArray, x: FloatArray, y: FloatArray, sxx: FloatArray, syy: FloatArray, sxy: FloatArray
) -> npt.NDArray[np.bool_]:
    """Exact a c == b^2 from integer-valued raw sums: int64 while a, b, c are below 2^31 (the
    products then fit), Python integers beyond.
    """
    sums = [np.rint(v).astype(np.int64) for v in (n, x, y, sxx, syy, sxy)]
    if all(float(np.max(np.abs(v))) < 2.0**15 for v in sums):  # a, b, c < 2^31
        k, ix, iy, ixx, iyy, ixy = sums
        a, b, c = k * ixx - ix * ix, k * ixy - ix * iy, k * iyy - iy * iy
        return np.asarray(a * c - b * b == 0)
    rows = zip(*(v.tolist() for v in sums), strict=True)
    return np.array(
        [
            (k * xx - u * u) * (k * yy - v * v) == (k * xy - u * v) ** 2
            for k, u, v, xx, yy, xy in rows
        ],
        dtype=bool,
    )


def collinear_from_scatter(
    count: int,
    sx: FloatArray,
    sy: FloatArray,
    sxx: FloatArray,
    syy: FloatArray,
    sxy: FloatArray,
) -> npt.NDArray[np.bool_]:
    """Exact collinearity test of grid-spaced points from their moment sums in cells about any
    origin (arrays (P,); the sums need not be integers, e.g. about the mass centre).

    n Sxx - Sx^2 = sum_{i<j} (x_i - x_j)^2 (and likewise b, c) does not depend on the origin, so
    for points whose differences are whole cells it is an integer: rounding recovers it exactly
    while the float error of the sums stays far below 1/2 (~1e-16 n^2 spread^2).
    """
    if count < 3:
        return np.ones(np.shape(sx), dtype=bool)
    a = np.rint(count * sxx - sx * sx)
    b = np.rint(count * sxy - sx * sy)
    c = np.rint(count * syy - sy * sy)
    if float(np.max(np.abs(a) + np.abs(b) + np.abs(c), initial=0.0)) < 2.0**31:
        # int64 products are exact
        ia, ib, ic = (v.astype(np.int64) for v in (a, b, c))
        return np.asarray(ia * ic - ib * ib == 0)
    ac, bb = a * c, b * b
    near = np.flatnonzero(ac - bb <= 4.0 * np.finfo(np.float64).eps * (ac + bb))
    collinear = np.zeros(a.shape, dtype=bool)
    collinear[near] = [
        int(p) * int(r) == int(q) ** 2 for p, q, r in zip(a[near], b[near], c[near], strict=True)
    ]
    return collinear


def centred_moments(
    columns: FloatArray,
    count: float,
    total_mass: float,
    module_size: float,
    all_actuated: bool = False,
    first_moments: bool = True,
) -> tuple[
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray | None,
    FloatArray | None,
    npt.NDArray[np.bool_],
]:
    """Moments about the mass centre, in m, from raw sums given column-first (10, P).

    ``columns[SX]`` ... ``columns[MXY]`` are the raw sums (cells) of P layouts (``sums.T`` of a
    (P, 10) array); ``count`` = actuated modules, ``total_mass`` kg, ``module_size`` m;
    ``all_actuated`` True when no module is passive (a faster exact collinearity test);
    ``first_moments`` False skips sx, sy (only the lambda3 term needs them).

    Returns sxx, syy, sxy (m^2, unit weights), wxx, wyy, wxy (kg m^2, mass weights), sx, sy (m,
    unit-weight first moments about the mass centre, or None), each (P,), and the exact
    collinearity of the actuated cells (P,) bool. Raw sums of integer cells are exact, so
    centring loses at most a few bits.
    """
    mx = columns[MX] / total_mass  # mass centre, in cells
    my = columns[MY] / total_mass
    l2 = module_size * module_size
    ux, uy = columns[SX], columns[SY]
    # sum w (x - mx)^2 = sum w x^2 - 2 mx sum w x + mx^2 sum w, per weight.
    sxx = (columns[SXX] - (2.0 * ux - count * mx) * mx) * l2
    syy = (columns[SYY] - (2.0 * uy - count * my) * my) * l2
    sxy = (columns[SXY] - mx * uy - my * ux + count * mx * my) * l2
    wxx = (columns[MXX] - total_mass * mx * mx) * l2
    wyy = (columns[MYY] - total_mass * my * my) * l2
    wxy = (columns[MXY] - total_mass * mx * my) * l2
    sx = sy = None
    if first_moments:
        sx = (ux - count * mx) * module_size
        sy = (uy - count * my) * module_size
    if all_actuated:
        # The mass centre is then a weighted mean of the cells: it lies on their line when they
        # are collinear, so det = sxx syy - sxy^2 = 0 exactly; otherwise det >= det of the
        # centred scatter >= l^4 / n^4 (see collinear_from_integer_moments). The float det is
        # within 32 n^2 eps T^2 l^4 of the exact one, T the largest raw Sxx + Syy (rounding of
        # the mass centre and the centring); rows below that get the exact integer test.
        det = sxx * syy - sxy * sxy
        raw = float(np.max(columns[SXX] + columns[SYY], initial=0.0)) * l2
        bound = 32.0 * count * count * np.finfo(np.float64).eps * raw * raw
        near = np.flatnonzero(det <= bound)
        collinear = np.zeros(det.shape, dtype=bool)
        if near.size:
            raw_rows = columns[:, near]
            collinear[near] = collinear_from_integer_moments(
                count, raw_rows[SX], raw_rows[SY], raw_rows[SXX], raw_rows[SYY], raw_rows[SXY]
            )
    else:
        collinear = collinear_from_integer_moments(
            count, ux, uy, columns[SXX], columns[SYY], columns[SXY]
        )
    return sxx, syy, sxy, wxx, wyy, wxy, sx, sy, collinear


def margins_from_sums(
    sums: FloatArray, x: FloatArray, y: FloatArray, model: FitnessModel
) -> FloatArray:
    """Hover margins (P,) N of candidates with raw sums (P, 10) and cell coordinates x, y (P, n).

    f = a + b x + c y with G [a, b, c] = M g [1, mx, my], G the unit-weight Gram matrix of
    [1, x, y]: sum f = M g and zero torque about the mass centre (mx, my), the minimum-norm
    allocation of ``fitness.hover_thrusts_cells`` written in raw cell coordinates.
    """
    mass = model.total_mass
    n = float(model.n_actuated)
    gram = np.empty((sums.shape[0], 3, 3))
    gram[:, 0, 0] = n
    gram[:, 0, 1] = gram[:, 1, 0] = sums[:, SX]
    gram[:, 0, 2] = gram[:, 2, 0] = sums[:, SY]
    gram[:, 1, 1] = sums[:, SXX]
    gram[:, 1, 2] = gram[:, 2, 1] = sums[:, SXY]
    gram[:, 2, 2] = sums[:, SYY]
    rhs = (
        mass
        * GRAVITY
        * np.stack([np.ones(sums.shape[0]), sums[:, MX] / mass, sums[:, MY] / mass], axis=1)
    )
    margin = np.full(sums.shape[0], -np.inf)
    ok = np.abs(np.linalg.det(gram)) > 1e-9
    if np.any(ok):
        coef = np.linalg.solve(gram[ok], rhs[ok][..., None])[..., 0]
        thrust = np.abs(coef[:, :1] + coef[:, 1:2] * x[ok] + coef[:, 2:3] * y[ok])
        # Passive modules give no thrust; the margin is the actuated modules' minimum.
        margin[ok] = np.min((model.max_thrusts - thrust)[:, model.actuated], axis=1)
    # Collinear candidates (singular G) keep -inf: they are under-actuated anyway.
    return margin
