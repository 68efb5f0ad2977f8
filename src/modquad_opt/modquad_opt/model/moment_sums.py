"""Fitness and hover margin of layouts from ten raw moment sums of their cells.

The fitness (``fitness.py``) of a layout depends only on ten raw moment sums of the cells,

    unit weight:  sum x, sum y, sum x^2, sum y^2, sum xy
    mass weight:  sum m x, sum m y, sum m x^2, sum m y^2, sum m xy       (cells, kg cells^2)

(the module inertias enter only through their layout-independent total), so a neighbour of a
layout (:mod:`.layout_neighbourhoods`) is scored from its updated sums without building it.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from modquad_common.geometry import GRAVITY

from .fitness import collinear_from_integer_moments, FitnessModel, terms_from_moments

IntArray = npt.NDArray[np.int64]

# Column order of the raw sums vector (see module docstring).
SX, SY, SXX, SYY, SXY, MX, MY, MXX, MYY, MXY = range(10)


def raw_sums(
    cells: IntArray, masses: np.ndarray, actuated: np.ndarray | None = None
) -> np.ndarray:
    """The ten raw sums (10,) of a layout's cells (n, 2) with module masses (n,) kg, in the
    column order above. The unit-weight sums count only ``actuated`` modules ((n,) bool, None =
    all): passive ones (max_thrust 0) have no column in D_hat (``fitness``).
    """
    x = cells[:, 0].astype(np.float64)
    y = cells[:, 1].astype(np.float64)
    feats = np.stack([x, y, x * x, y * y, x * y])  # (5, n)
    weights = np.ones(cells.shape[0]) if actuated is None else np.asarray(actuated, dtype=float)
    unit = feats @ weights
    return np.concatenate([unit, feats @ masses])


def fitness_from_sums(
    sums: np.ndarray, model: FitnessModel, collinear: npt.NDArray[np.bool_]
) -> np.ndarray:
    """Fitness of candidates given raw sums (P, 10) in cells (see module docstring).

    ``collinear`` (P,) flags candidates known to be collinear; the exact integer moment test
    of the actuated modules (``fitness.collinear_from_integer_moments``) is applied on top, so
    a layout whose actuated modules are collinear is caught even when a passive one is off
    their line.
    """
    n = float(model.n_actuated)
    mass = model.total_mass
    l2 = model.module_size**2
    mx = sums[:, MX] / mass
    my = sums[:, MY] / mass
    sxx = (sums[:, SXX] - 2 * mx * sums[:, SX] + n * mx * mx) * l2
    syy = (sums[:, SYY] - 2 * my * sums[:, SY] + n * my * my) * l2
    sxy = (sums[:, SXY] - mx * sums[:, SY] - my * sums[:, SX] + n * mx * my) * l2
    wxx = (sums[:, MXX] - mass * mx * mx) * l2
    wyy = (sums[:, MYY] - mass * my * my) * l2
    wxy = (sums[:, MXY] - mass * mx * my) * l2
    # The exact integer collinearity test of ``fitness.fitness_from_raw_sums`` (the actuated
    # modules' cells), without scoring the batch twice.
    collinear = np.asarray(collinear) | collinear_from_integer_moments(
        np.full(sums.shape[0], n),
        sums[:, SX],
        sums[:, SY],
        sums[:, SXX],
        sums[:, SYY],
        sums[:, SXY],
    )
    sx = (sums[:, SX] - n * mx) * model.module_size  # first moments: the lambda3 term
    sy = (sums[:, SY] - n * my) * model.module_size
    fitness = terms_from_moments(sxx, syy, sxy, wxx, wyy, wxy, model, collinear, sx, sy).fitness
    return np.where(np.isfinite(fitness), fitness, -np.inf)


def margins_from_sums(
    sums: np.ndarray, x: np.ndarray, y: np.ndarray, model: FitnessModel
) -> np.ndarray:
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
