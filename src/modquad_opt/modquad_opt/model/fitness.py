"""Fitness of flight structures (paper Sec. IV-A), per structure and vectorised.

For a structure with module positions d_i (m, mass-centre origin) and total inertia J_S::

    D_hat = [[d_1]x ... [d_n]x]        (3 x 3n)
    D_bar = J_S^-1 D_hat               (eq. dhat)
    fitness = -lambda1 cond(D_bar) - lambda2 sigma_max(pinv(D_bar))^2     (eq. fitness)
            = -lambda1 sigma_max/sigma_min - lambda2 / sigma_min^2

(the "max(svd(D))^2" of the paper's computeFitness listing is a typo). Collinear layouts are
under-actuated and get exactly ``-inf`` by an integer test on the cells.

Beyond the paper, an optional third term ``- lambda3 E_hover`` weighs the hover thrust energy
E_hover = sum_i T_i^2 (N^2) of the minimum-norm allocation of the level hover wrench
[0, 0, M g, 0, 0, 0]: the part of the flight energy that depends on the layout through the split
of the weight and that the paper's two terms do not model. lambda3 (1/N^2) defaults to 0, which
leaves the paper's fitness unchanged bit for bit. In closed form (see
:func:`hover_energy_from_moments`) E_hover = (M g)^2 [G^-1]_00 with G the 3x3 Gram matrix of
[1; x; y] over the modules.

The vectorised form uses that every matrix involved is block diagonal for a planar layout:
``D_hat D_hat^T = sum_i [d_i]x [d_i]x^T`` and J_S both have an xy 2x2 block and a zz entry, so the
squared singular values of D_bar are the eigenvalues of J^-1 P J^-1 per block, in closed form
from six moment sums (weighted and unweighted x^2, y^2, xy). Units: sigma in 1/(kg m), so
1/sigma_min^2 in kg^2 m^2 (thrust energy per squared angular acceleration, eq. obj2).

Passive modules (max_thrust 0: a dead module carried as payload) keep their mass and inertia in
the mass centre and J_S but give no thrust, so D_hat (and D_bar) keeps only the *actuated*
modules' columns ``[d_i]x``, the collinearity test looks at the actuated modules, and the hover
allocation spreads M g over the actuated modules only (the margin is their minimum).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from modquad_common.geometry import GRAVITY, skew
from modquad_common.inventory import Module
from modquad_common.module_model import DEFAULT_MODULE_SIZE
from modquad_common.structure import (
    allocation_matrix,
    FlightStructure,
    is_collinear,
    total_inertia,
)

#: A batch of moment sums (P,): m^2 (unit weights) or kg m^2 (mass weights).
Moment = npt.NDArray[np.float64]
#: sxx, syy, sxy (unit weights) and wxx, wyy, wxy (mass weights) of a batch.
Moments = tuple[Moment, Moment, Moment, Moment, Moment, Moment]

#: Default weight of the hover-energy term, 1/N^2: off, so the fitness is the paper's.
DEFAULT_LAMBDA3 = 0.0
#: Default weights. lambda1 = 1 weighs the dimensionless condition number; lambda2 = 1 kg^-2 m^-2
#: weighs 1/sigma_min^2 as it is. The second term is then ~145x the first on case1, ~210x on case2
#: and ~3x on five_equal (the paper's case 1 also converges far below -cond, near -1000), so the
#: optimum is the thrust-efficient layout and cond separates near-equal ones.
DEFAULT_LAMBDA1 = 1.0
DEFAULT_LAMBDA2 = 1.0

# Evaluate populations in chunks that keep the feature arrays in cache.
_CHUNK = 4096


@dataclass(frozen=True, eq=False)
class FitnessModel:
    """What the fitness of a layout depends on besides the layout: the modules and the weights.

    Attributes
    ----------
    masses : float array (n,), kg
    inertias : float array (n, 3), principal moments about each module centre, kg m^2
    max_thrusts : float array (n,), N
    module_size : float, m
    lambda1, lambda2 : float, weights of cond(D_bar) and sigma_max(pinv(D_bar))^2
    lambda3 : float, 1/N^2, weight of the minimum-norm hover thrust energy (0 = the paper's
        fitness)
    """

    masses: npt.NDArray[np.float64]
    inertias: npt.NDArray[np.float64]
    max_thrusts: npt.NDArray[np.float64]
    module_size: float = DEFAULT_MODULE_SIZE
    lambda1: float = DEFAULT_LAMBDA1
    lambda2: float = DEFAULT_LAMBDA2
    lambda3: float = DEFAULT_LAMBDA3
    _weights: npt.NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("masses", "inertias", "max_thrusts"):
            value = np.array(getattr(self, name), dtype=np.float64)
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        # Columns: unit weights (moments of D_hat) and masses (moments of J_S).
        # Unit weights count only actuated modules: D_hat holds the actuated columns only.
        weights = np.stack([(self.max_thrusts > 0.0).astype(np.float64), self.masses], axis=1)
        weights.setflags(write=False)
        object.__setattr__(self, "_weights", weights)

    @classmethod
    def from_modules(
        cls,
        modules: Sequence[Module],
        module_size: float = DEFAULT_MODULE_SIZE,
        lambda1: float = DEFAULT_LAMBDA1,
        lambda2: float = DEFAULT_LAMBDA2,
        lambda3: float = DEFAULT_LAMBDA3,
    ) -> FitnessModel:
        return cls(
            masses=np.array([m.mass for m in modules]),
            inertias=np.array([m.inertia for m in modules]),
            max_thrusts=np.array([m.max_thrust for m in modules]),
            module_size=float(module_size),
            lambda1=float(lambda1),
            lambda2=float(lambda2),
            lambda3=float(lambda3),
        )

    @property
    def n(self) -> int:
        return int(self.masses.shape[0])

    @property
    def total_mass(self) -> float:
        return float(self.masses.sum())

    @property
    def actuated(self) -> npt.NDArray[np.bool_]:
        """(n,) True for modules that give thrust (max_thrust > 0); False for passive ones."""
        return self.max_thrusts > 0.0

    @property
    def n_actuated(self) -> int:
        return int(np.count_nonzero(self.max_thrusts > 0.0))


@dataclass(frozen=True)
class FitnessBatch:
    """Fitness terms of a population, each a float array (P,).

    ``fitness`` is -inf and ``condition`` +inf and ``sigma_min`` 0 for collinear layouts.
    """

    fitness: npt.NDArray[np.float64]
    condition: npt.NDArray[np.float64]
    sigma_min: npt.NDArray[np.float64]


def hover_energy_from_moments(
    sx: Moment,
    sy: Moment,
    sxx: Moment,
    syy: Moment,
    sxy: Moment,
    n: int,
    total_mass: float,
    gravity: float = GRAVITY,
) -> Moment:
    """Minimum-norm level-hover thrust energy sum_i T_i^2, N^2, from moment sums (arrays (P,)).

    sx, sy (m) and sxx, syy, sxy (m^2) are unit-weight sums of x, y, x^2, y^2, xy about the mass
    centre (sx, sy are not 0 where the module centroid is off the mass centre). The vertical
    forces f = G-row-space of [1; x; y] solve G c = [M g, 0, 0]; E = f.f = c.[M g, 0, 0] =
    (M g)^2 [G^-1]_00 = (M g)^2 (sxx syy - sxy^2) / det G. Collinear layouts (det G = 0) give nan.
    """
    minor = sxx * syy - sxy * sxy
    det = n * minor - sx * (sx * syy - sxy * sy) + sy * (sx * sxy - sxx * sy)
    weight = total_mass * gravity
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(det > 0, weight * weight * minor / det, np.nan)


def terms_from_moments(
    sxx: Moment,
    syy: Moment,
    sxy: Moment,
    wxx: Moment,
    wyy: Moment,
    wxy: Moment,
    model: FitnessModel,
    collinear: npt.NDArray[np.bool_],
    sx: Moment | None = None,
    sy: Moment | None = None,
) -> FitnessBatch:
    """Closed-form singular values of D_bar from centred moment sums (arrays (P,)).

    s.. are unit-weight sums of x^2, y^2, xy (m^2); w.. the mass-weighted ones (kg m^2).
    sx, sy (m), the unit-weight first moments about the mass centre, are needed only when
    ``model.lambda3`` is not 0 (the hover-energy term, :func:`hover_energy_from_moments`).
    """
    own = model.inertias.sum(axis=0)
    # J_S xy block [[a, b], [b, c]] and zz entry; P = D_hat D_hat^T xy block [[p, q], [q, r]].
    a = own[0] + wyy
    c = own[1] + wxx
    b = -wxy
    jzz = own[2] + wxx + wyy
    p, q, r = syy, -sxy, sxx
    det_j = a * c - b * b
    # A = J^-1 = [[c, -b], [-b, a]] / det_j ; M = A P A (symmetric 2x2).
    inv11, inv12, inv22 = c / det_j, -b / det_j, a / det_j
    t11 = inv11 * p + inv12 * q
    t12 = inv11 * q + inv12 * r
    t21 = inv12 * p + inv22 * q
    t22 = inv12 * q + inv22 * r
    m11 = t11 * inv11 + t12 * inv12
    m12 = t11 * inv12 + t12 * inv22
    m22 = t21 * inv12 + t22 * inv22
    half_trace = 0.5 * (m11 + m22)
    # Discriminant as a sum of squares: no cancellation near equal eigenvalues.
    spread = np.sqrt((0.5 * (m11 - m22)) ** 2 + m12 * m12)
    lam_max_xy = half_trace + spread
    with np.errstate(divide="ignore", invalid="ignore"):
        lam_min_xy = (p * r - q * q) / (det_j * det_j) / lam_max_xy  # det(M) / lambda_max
        lam_z = (sxx + syy) / (jzz * jzz)
        lam_max = np.maximum(lam_max_xy, lam_z)
        lam_min = np.minimum(lam_min_xy, lam_z)
        condition = np.sqrt(lam_max / lam_min)
        fitness = -model.lambda1 * condition - model.lambda2 / lam_min
    if model.lambda3 != 0.0:
        if sx is None or sy is None:
            raise ValueError("lambda3 != 0 needs the first moments sx, sy of the layouts")
        energy = hover_energy_from_moments(
            sx, sy, sxx, syy, sxy, model.n_actuated, model.total_mass
        )
        fitness = fitness - model.lambda3 * energy
    sigma_min = np.sqrt(np.maximum(lam_min, 0.0))
    fitness = np.where(collinear, -np.inf, fitness)
    condition = np.where(collinear, np.inf, condition)
    sigma_min = np.where(collinear, 0.0, sigma_min)
    return FitnessBatch(fitness=fitness, condition=condition, sigma_min=sigma_min)


def collinear_from_integer_moments(
    count: Moment, sx: Moment, sy: Moment, sxx: Moment, syy: Moment, sxy: Moment
) -> npt.NDArray[np.bool_]:
    """Exact collinearity test from raw unit-weight moment sums of integer cells (arrays (P,)).

    With a = n Sxx - Sx^2, c = n Syy - Sy^2, b = n Sxy - Sx Sy (n^2 times the centred second
    moments, integers), the cells lie on one line iff that matrix is singular: a c == b^2
    (a c >= b^2 always). The sums are exact in float64 for grid cells; a, b, c are rounded to
    int64 and the determinant taken there (|a c| <= (n^2 spread^2)^2, far below 2^63 for
    n <= 200 modules spanning <= 200 cells).
    """

    def exact(value: Moment) -> npt.NDArray[np.int64]:
        return np.rint(np.asarray(value, dtype=np.float64)).astype(np.int64)

    n, x, y = exact(count), exact(sx), exact(sy)
    a = n * exact(sxx) - x * x
    c = n * exact(syy) - y * y
    b = n * exact(sxy) - x * y
    return np.asarray(a * c - b * b == 0) | (n < 3)


def evaluate_positions(positions: npt.ArrayLike, model: FitnessModel) -> FitnessBatch:
    """Fitness of a population given module positions.

    Parameters
    ----------
    positions : float array (P, n, 2) or (P, n, 3)
        d_i in m, relative to each structure's mass centre, of layouts on the grid of pitch
        ``model.module_size`` (z, if given, is ignored: layouts are planar).
    model : FitnessModel
    """
    d = np.asarray(positions, dtype=np.float64)
    if d.ndim == 2:
        d = d[None]
    total, n = d.shape[0], d.shape[1]
    out = [np.empty(total) for _ in range(3)]
    features = np.empty((3, min(_CHUNK, total), n))
    for start in range(0, total, _CHUNK):
        chunk = d[start : start + _CHUNK]
        rows = chunk.shape[0]
        x = chunk[..., 0]
        y = chunk[..., 1]
        buffer = features[:, :rows]
        np.multiply(x, x, out=buffer[0])
        np.multiply(y, y, out=buffer[1])
        np.multiply(x, y, out=buffer[2])
        sums = (buffer.reshape(3 * rows, n) @ model._weights).reshape(3, rows, 2)
        sxx, syy, sxy = sums[0, :, 0], sums[1, :, 0], sums[2, :, 0]
        # Positions are grid-spaced: offsets from module 1 in cells are exact integers.
        offsets = np.rint((chunk[..., :2] - chunk[:, :1, :2]) / model.module_size)
        collinear = np.atleast_1d(is_collinear(offsets[:, model.actuated].astype(np.int64)))
        # unit-weight first moments (actuated modules only), for the lambda3 term
        unit = model._weights[:, 0]
        first = (x @ unit, y @ unit) if model.lambda3 != 0.0 else (None, None)
        batch = terms_from_moments(
            sxx, syy, sxy, sums[0, :, 1], sums[1, :, 1], sums[2, :, 1], model, collinear, *first
        )
        stop = start + rows
        out[0][start:stop], out[1][start:stop], out[2][start:stop] = (
            batch.fitness,
            batch.condition,
            batch.sigma_min,
        )
    return FitnessBatch(*out)


def _centred_moments(cells: np.ndarray, model: FitnessModel) -> tuple[Moment, ...]:
    """Centred moment sums of integer cells (P, n, 2) about the mass centre.

    Returns sxx, syy, sxy (m^2, unit weights) and wxx, wyy, wxy (kg m^2, mass weights), each (P,),
    then sx, sy (m, unit-weight first moments about the mass centre).
    Cells are small integers, so the raw sums are exact and centring loses at most a few bits.
    """
    rows, n = cells.shape[0], cells.shape[1]
    cx = cells[..., 0].astype(np.float64)
    cy = cells[..., 1].astype(np.float64)
    features = np.empty((5, rows, n))
    features[0] = cx
    features[1] = cy
    np.multiply(cx, cx, out=features[2])
    np.multiply(cy, cy, out=features[3])
    np.multiply(cx, cy, out=features[4])
    sums = (features.reshape(5 * rows, n) @ model._weights).reshape(5, rows, 2)
    count = float(model.n_actuated)
    mass = model.total_mass
    mx = sums[0, :, 1] / mass  # mass centre, in cells
    my = sums[1, :, 1] / mass
    l2 = model.module_size**2
    # sum w (x - mx)^2 = sum w x^2 - 2 mx sum w x + mx^2 sum w, per weight column.
    sxx = (sums[2, :, 0] - (2 * sums[0, :, 0] - count * mx) * mx) * l2
    syy = (sums[3, :, 0] - (2 * sums[1, :, 0] - count * my) * my) * l2
    sxy = (sums[4, :, 0] - mx * sums[1, :, 0] - my * sums[0, :, 0] + count * mx * my) * l2
    wxx = (sums[2, :, 1] - mass * mx * mx) * l2
    wyy = (sums[3, :, 1] - mass * my * my) * l2
    wxy = (sums[4, :, 1] - mass * mx * my) * l2
    sx = (sums[0, :, 0] - count * mx) * model.module_size
    sy = (sums[1, :, 0] - count * my) * model.module_size
    return sxx, syy, sxy, wxx, wyy, wxy, sx, sy


def raw_sums_cells(cells: npt.ArrayLike, model: FitnessModel) -> npt.NDArray[np.float64]:
    """The ten raw moment sums of layouts (P, n, 2) or (n, 2) -> (P, 10) or (10,), in cells.

    Columns: unit-weight (actuated modules only) sum x, y, x^2, y^2, xy, then the mass-weighted
    (kg cells, kg cells^2) sums of the same. A layout change adds or subtracts a few terms, so a
    search can score a neighbourhood by :func:`fitness_from_raw_sums` without building layouts.
    """
    cells = np.asarray(cells)
    x = cells[..., 0].astype(np.float64)
    y = cells[..., 1].astype(np.float64)
    features = np.stack([x, y, x * x, y * y, x * y], axis=-2)  # (..., 5, n)
    unit, mass = features @ model._weights[:, 0], features @ model._weights[:, 1]
    return np.concatenate([unit, mass], axis=-1)


def fitness_from_raw_sums(sums: npt.ArrayLike, model: FitnessModel) -> FitnessBatch:
    """Fitness terms of layouts given their raw sums (P, 10) (see :func:`raw_sums_cells`).

    Collinearity of the actuated modules is decided exactly from the integer unit-weight moments
    (the centred second-moment matrix is singular), as :func:`evaluate_cells` does on cells.
    """
    sums = np.atleast_2d(np.asarray(sums, dtype=np.float64))
    count = float(model.n_actuated)
    mass = model.total_mass
    l2 = model.module_size**2
    mx = sums[:, 5] / mass
    my = sums[:, 6] / mass
    sxx = (sums[:, 2] - 2 * mx * sums[:, 0] + count * mx * mx) * l2
    syy = (sums[:, 3] - 2 * my * sums[:, 1] + count * my * my) * l2
    sxy = (sums[:, 4] - mx * sums[:, 1] - my * sums[:, 0] + count * mx * my) * l2
    wxx = (sums[:, 7] - mass * mx * mx) * l2
    wyy = (sums[:, 8] - mass * my * my) * l2
    wxy = (sums[:, 9] - mass * mx * my) * l2
    # The raw unit-weight (actuated) sums are integers: collinearity is decided exactly.
    collinear = collinear_from_integer_moments(
        np.full(sums.shape[0], count), sums[:, 0], sums[:, 1], sums[:, 2], sums[:, 3], sums[:, 4]
    )
    sx = (sums[:, 0] - count * mx) * model.module_size  # first moments: the lambda3 term
    sy = (sums[:, 1] - count * my) * model.module_size
    return terms_from_moments(sxx, syy, sxy, wxx, wyy, wxy, model, collinear, sx, sy)


def evaluate_cells(cells: npt.ArrayLike, model: FitnessModel) -> FitnessBatch:
    """Fitness of a population of layouts given as integer grid cells (P, n, 2) (or one (n, 2)).

    Cells may be translated arbitrarily; the mass centre is removed analytically.
    """
    cells = np.asarray(cells)
    if cells.ndim == 2:
        cells = cells[None]
    total = cells.shape[0]
    out = [np.empty(total) for _ in range(3)]
    for start in range(0, total, _CHUNK):
        chunk = cells[start : start + _CHUNK]
        sxx, syy, sxy, wxx, wyy, wxy, sx, sy = _centred_moments(chunk, model)
        collinear = np.atleast_1d(is_collinear(chunk[:, model.actuated]))
        batch = terms_from_moments(sxx, syy, sxy, wxx, wyy, wxy, model, collinear, sx, sy)
        stop = start + chunk.shape[0]
        out[0][start:stop], out[1][start:stop], out[2][start:stop] = (
            batch.fitness,
            batch.condition,
            batch.sigma_min,
        )
    return FitnessBatch(*out)


def hover_thrusts_cells(cells: npt.ArrayLike, model: FitnessModel) -> npt.NDArray[np.float64]:
    """Minimum-norm hover allocation of a population, thrust per module in N, (P, n).

    Hover (level, at rest) needs the wrench [0, 0, M g, 0, 0, 0]. With planar d_i the minimum-norm
    force set has no horizontal part and vertical forces f = a + b x + c y (the row space of
    [1; x; y]), from the 3x3 normal equations. It is not proportional to module mass unless all
    masses are equal. A negative f_i is a module flipped by its gimbal; its thrust is |f_i|.
    Collinear layouts get the minimum-norm solution of the singular system (lstsq). Passive
    modules (max_thrust 0) get 0 and the actuated ones carry M g.
    """
    cells = np.asarray(cells)
    if cells.ndim == 2:
        cells = cells[None]
    pitch = model.module_size
    mass = model.total_mass
    mx = cells[..., 0] @ model.masses / mass
    my = cells[..., 1] @ model.masses / mass
    x = (cells[..., 0] - mx[:, None]) * pitch
    y = (cells[..., 1] - my[:, None]) * pitch
    active = model.actuated.astype(np.float64)
    basis = np.stack([np.ones_like(x), x, y], axis=1) * active  # (P, 3, n)
    gram = basis @ basis.transpose(0, 2, 1)  # (P, 3, 3)
    rhs = np.zeros((cells.shape[0], 3))
    rhs[:, 0] = mass * GRAVITY
    coef = np.empty_like(rhs)
    collinear = np.atleast_1d(is_collinear(cells[:, model.actuated]))
    if np.any(~collinear):
        coef[~collinear] = np.linalg.solve(gram[~collinear], rhs[~collinear][..., None])[..., 0]
    for k in np.flatnonzero(collinear):
        coef[k] = np.linalg.lstsq(gram[k], rhs[k], rcond=None)[0]
    return np.abs(np.einsum("pk,pkn->pn", coef, basis))


def hover_margins_cells(cells: npt.ArrayLike, model: FitnessModel) -> npt.NDArray[np.float64]:
    """Hover thrust margin, N, (P,): min over actuated modules of max_thrust_i - hover thrust_i.
    Negative when some module would have to exceed its max thrust to hover.
    """
    slack = model.max_thrusts - hover_thrusts_cells(cells, model)
    return np.min(slack[..., model.actuated], axis=-1)


# ---------------------------------------------------------------------------------------------
# Per-structure reference forms (plain linear algebra, used for reporting and as test oracles).


def d_bar(
    positions: npt.ArrayLike,
    masses: npt.ArrayLike,
    inertias: npt.ArrayLike,
    actuated: npt.ArrayLike | None = None,
) -> np.ndarray:
    """D_bar = J_S^-1 [[d_i]x for actuated i], (3, 3 n_actuated), 1/(kg m).

    J_S holds every module; ``actuated`` (n,) bool selects the columns (None = all modules).
    """
    d = np.asarray(positions, dtype=np.float64)
    if d.shape[-1] == 2:
        d = np.concatenate([d, np.zeros(d.shape[:-1] + (1,))], axis=-1)
    columns = d if actuated is None else d[np.asarray(actuated, dtype=bool)]
    d_hat = np.concatenate(list(skew(columns)), axis=1)
    return np.linalg.solve(total_inertia(d, masses, inertias), d_hat)


@dataclass(frozen=True)
class StructureFitness:
    """Fitness terms of one structure (see module docstring for units)."""

    fitness: float
    condition: float
    sigma_min: float
    hover_margin: float
    hover_thrusts: npt.NDArray[np.float64]


def structure_fitness(
    structure: FlightStructure,
    lambda1: float = DEFAULT_LAMBDA1,
    lambda2: float = DEFAULT_LAMBDA2,
    lambda3: float = DEFAULT_LAMBDA3,
) -> StructureFitness:
    """Fitness by an SVD of D_bar and hover thrusts by pinv(W) — the plain reference forms
    (the lambda3 term is sum_i T_i^2 of those pinv(W) hover thrusts).
    """
    actuated = structure.max_thrusts > 0.0
    matrix = d_bar(structure.positions, structure.masses, structure.inertias, actuated)
    sigma = np.linalg.svd(matrix, compute_uv=False)
    thrusts = hover_thrusts_pinv(structure.positions, structure.total_mass, actuated)
    margin = float(np.min((structure.max_thrusts - thrusts)[actuated]))
    if not structure.over_actuated:
        return StructureFitness(-np.inf, np.inf, 0.0, margin, thrusts)
    condition = float(sigma[0] / sigma[-1])
    fitness = -lambda1 * condition - lambda2 / float(sigma[-1]) ** 2
    if lambda3 != 0.0:
        fitness -= lambda3 * float(thrusts @ thrusts)
    return StructureFitness(fitness, condition, float(sigma[-1]), margin, thrusts)


def hover_thrusts_pinv(
    positions: npt.ArrayLike, total_mass: float, actuated: npt.ArrayLike | None = None
) -> npt.NDArray[np.float64]:
    """Minimum-norm hover thrust per module (N) from pinv(W) of the (6, 3 n_actuated) allocation
    matrix of the actuated modules (``actuated`` (n,) bool, None = all); passive modules get 0.
    """
    d = np.asarray(positions, dtype=np.float64)
    mask = np.ones(d.shape[0], dtype=bool)
    if actuated is not None:
        mask = np.asarray(actuated, dtype=bool)
    wrench = np.array([0.0, 0.0, total_mass * GRAVITY, 0.0, 0.0, 0.0])
    forces = np.linalg.pinv(allocation_matrix(d[mask])) @ wrench
    thrusts = np.zeros(d.shape[0])
    thrusts[mask] = np.linalg.norm(forces.reshape(-1, 3), axis=1)
    return thrusts
