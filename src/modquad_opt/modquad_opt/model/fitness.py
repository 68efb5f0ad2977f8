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

from .moment_sums import centred_moments, collinear_from_scatter, N_SUMS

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
    unit_weights : float array (n,), derived: 1 for actuated modules, 0 for passive ones (the
        weights of the unit-weight moment sums: D_hat holds the actuated columns only)
    own_inertia : float array (3,), derived: sum of the modules' own principal moments, kg m^2
    """

    masses: npt.NDArray[np.float64]
    inertias: npt.NDArray[np.float64]
    max_thrusts: npt.NDArray[np.float64]
    module_size: float = DEFAULT_MODULE_SIZE
    lambda1: float = DEFAULT_LAMBDA1
    lambda2: float = DEFAULT_LAMBDA2
    lambda3: float = DEFAULT_LAMBDA3
    unit_weights: npt.NDArray[np.float64] = field(init=False, repr=False)
    own_inertia: npt.NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("masses", "inertias", "max_thrusts"):
            value = np.array(getattr(self, name), dtype=np.float64)
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        # Unit weights (moments of D_hat) count only actuated modules; masses weigh J_S.
        unit = (self.max_thrusts > 0.0).astype(np.float64)
        unit.setflags(write=False)
        object.__setattr__(self, "unit_weights", unit)
        own = self.inertias.sum(axis=0)  # summed own moments: all J_S needs of the inertias
        own.setflags(write=False)
        object.__setattr__(self, "own_inertia", own)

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
    det_p: Moment | None = None,
) -> FitnessBatch:
    """Closed-form singular values of D_bar from centred moment sums (arrays (P,)).

    s.. are unit-weight sums of x^2, y^2, xy (m^2); w.. the mass-weighted ones (kg m^2).
    sx, sy (m), the unit-weight first moments about the mass centre, are needed only when
    ``model.lambda3`` is not 0 (the hover-energy term, :func:`hover_energy_from_moments`);
    ``det_p`` = sxx syy - sxy^2 (m^4) if the caller has it already.
    """
    own = model.own_inertia
    # J_S xy block [[a, -w], [-w, c]] and zz entry; P = D_hat D_hat^T xy block
    # [[syy, -sxy], [-sxy, sxx]]. M = J^-1 P J^-1 = N / det(J)^2 with N = adj(J) P adj(J).
    a = wyy + own[0]
    c = wxx + own[1]
    w = wxy
    jzz = wxx + wyy
    jzz += own[2]
    ww = w * w
    det_j = a * c - ww
    two_ws = w * sxy
    two_ws += two_ws
    c_syy = c * syy
    a_sxx = a * sxx
    n11 = c * (c_syy - two_ws) + ww * sxx
    n22 = a * (a_sxx - two_ws) + ww * syy
    n12 = w * (c_syy + a_sxx) - (det_j + ww + ww) * sxy  # a c + w^2 = det_j + 2 w^2
    # Twice the largest eigenvalue of N; the discriminant as a sum of squares (no cancellation
    # near equal eigenvalues).
    largest = np.hypot(n11 - n22, n12 + n12)
    largest += n11
    largest += n22
    with np.errstate(divide="ignore", invalid="ignore"):
        lam_max_xy = 0.5 * largest / (det_j * det_j)
        if det_p is None:
            det_p = sxx * syy - sxy * sxy
        lam_min_xy = 2.0 * det_p / largest  # det(M) / lambda_max
        lam_z = (sxx + syy) / (jzz * jzz)
        lam_max = np.maximum(lam_max_xy, lam_z)
        lam_min = np.minimum(lam_min_xy, lam_z)
        condition = np.sqrt(lam_max / lam_min)
        fitness = -model.lambda2 / lam_min
        fitness -= model.lambda1 * condition
    if model.lambda3 != 0.0:
        if sx is None or sy is None:
            raise ValueError("lambda3 != 0 needs the first moments sx, sy of the layouts")
        energy = hover_energy_from_moments(
            sx, sy, sxx, syy, sxy, model.n_actuated, model.total_mass
        )
        fitness = fitness - model.lambda3 * energy
    sigma_min = np.sqrt(np.maximum(lam_min, 0.0))
    if np.any(collinear):
        fitness = np.where(collinear, -np.inf, fitness)
        condition = np.where(collinear, np.inf, condition)
        sigma_min = np.where(collinear, 0.0, sigma_min)
    return FitnessBatch(fitness=fitness, condition=condition, sigma_min=sigma_min)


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
    # Unit-weight first moments are needed by the lambda3 term and, with passive modules, by
    # the collinearity test; otherwise the test needs only the second moments.
    first_moments = model.lambda3 != 0.0 or model.n_actuated < n
    features = np.empty((5 if first_moments else 3, min(_CHUNK, total), n))
    for start in range(0, total, _CHUNK):
        chunk = d[start : start + _CHUNK]
        rows = chunk.shape[0]
        buffer = features[:, :rows]
        if first_moments:
            x, y = buffer[3], buffer[4]
            x[...] = chunk[..., 0]
            y[...] = chunk[..., 1]
        else:
            x, y = chunk[..., 0], chunk[..., 1]
        np.multiply(x, x, out=buffer[0])
        np.multiply(y, y, out=buffer[1])
        np.multiply(x, y, out=buffer[2])
        # Two matrix-vector products: faster than one (k rows, n) @ (n, 2) product.
        flat = buffer.reshape(-1, n)
        unit = (flat @ model.unit_weights).reshape(-1, rows)
        # (the mass-weighted first moments about the mass centre are 0: not needed)
        mass = (flat[: 3 * rows] @ model.masses).reshape(3, rows)
        sxx, syy, sxy = unit[:3]
        det_p = None
        if first_moments:
            sx, sy = unit[3], unit[4]
            pitch = model.module_size
            # Grid-spaced positions: the scatter of the actuated modules in cells is an integer.
            collinear = collinear_from_scatter(
                model.n_actuated, sx / pitch, sy / pitch, *(unit[:3] / (pitch * pitch))
            )
        else:
            sx = sy = None
            det_p = sxx * syy - sxy * sxy  # shared with the closed form
            collinear = _collinear_all_actuated(chunk, sxx, syy, sxy, det_p, model.module_size)
        batch = terms_from_moments(
            sxx, syy, sxy, mass[0], mass[1], mass[2], model, collinear, sx, sy, det_p
        )
        stop = start + rows
        out[0][start:stop], out[1][start:stop], out[2][start:stop] = (
            batch.fitness,
            batch.condition,
            batch.sigma_min,
        )
    return FitnessBatch(*out)


def _collinear_all_actuated(
    positions: npt.NDArray[np.float64],
    sxx: Moment,
    syy: Moment,
    sxy: Moment,
    det: Moment,
    module_size: float,
) -> npt.NDArray[np.bool_]:
    """Exact collinearity of grid layouts (P, n, 2) of actuated modules only, in m about their
    mass centres, from their unit-weight second moments about it (m^2, arrays (P,)) and
    ``det`` = sxx syy - sxy^2 (m^4).

    The mass centre is a weighted mean of the modules, so it lies on their line when they are
    collinear, and then det = sxx syy - sxy^2 = 0 exactly. Otherwise det >= det of the centred
    scatter = l^4 (a c - b^2) / n^4 >= l^4 / n^4, (a c - b^2) being a positive integer
    (:func:`moment_sums.collinear_from_scatter`). The float det is within 64 n eps trace^2 of the
    exact one (rounding of the sums and of the positions, with a wide margin), so rows above that
    are not collinear and the few below are decided by the exact integer test.
    """
    n = positions.shape[1]
    trace = float(np.max(sxx) + np.max(syy)) if det.size else 0.0  # >= every row's trace
    near = np.flatnonzero(det <= 64.0 * n * np.finfo(np.float64).eps * trace * trace)
    collinear = np.zeros(det.shape, dtype=bool)
    if near.size:
        first = positions[near].sum(axis=1) / module_size  # (k, 2): sum x, sum y in cells
        l2 = module_size * module_size
        collinear[near] = collinear_from_scatter(
            n, first[:, 0], first[:, 1], sxx[near] / l2, syy[near] / l2, sxy[near] / l2
        )
    return collinear


def fitness_from_raw_sums(
    sums: npt.ArrayLike,
    model: FitnessModel,
    collinear: npt.ArrayLike | None = None,
) -> FitnessBatch:
    """Fitness terms of layouts given their raw sums (P, 10) (:func:`moment_sums.raw_sums`).

    Collinearity of the actuated modules is decided exactly from the integer unit-weight sums;
    ``collinear`` (P,) bool optionally flags further candidates to score -inf (e.g. known to be
    collinear by construction). A fitness that is not finite (a degenerate candidate) is -inf.
    """
    sums = np.atleast_2d(np.asarray(sums, dtype=np.float64))
    sxx, syy, sxy, wxx, wyy, wxy, sx, sy, exact = centred_moments(
        sums.T,
        float(model.n_actuated),
        model.total_mass,
        model.module_size,
        all_actuated=model.n_actuated == model.n,
        first_moments=model.lambda3 != 0.0,
    )
    if collinear is not None:
        exact = exact | np.asarray(collinear, dtype=bool)
    batch = terms_from_moments(sxx, syy, sxy, wxx, wyy, wxy, model, exact, sx, sy)
    if not np.any(np.isnan(batch.fitness)):
        return batch
    fitness = np.where(np.isnan(batch.fitness), -np.inf, batch.fitness)
    return FitnessBatch(fitness, batch.condition, batch.sigma_min)


def evaluate_cells(cells: npt.ArrayLike, model: FitnessModel) -> FitnessBatch:
    """Fitness of a population of layouts given as integer grid cells (P, n, 2) (or one (n, 2)).

    Cells may be translated arbitrarily; the mass centre is removed analytically.
    """
    cells = np.asarray(cells)
    if cells.ndim == 2:
        cells = cells[None]
    total, n = cells.shape[0], cells.shape[1]
    out = [np.empty(total) for _ in range(3)]
    rows = min(_CHUNK, total)
    features = np.empty((5, rows, n))
    columns = np.empty((N_SUMS, rows))
    count = float(model.n_actuated)
    all_actuated = model.n_actuated == n
    for start in range(0, total, _CHUNK):
        chunk = cells[start : start + _CHUNK]
        rows = chunk.shape[0]
        buffer = features[:, :rows]
        buffer[:2] = chunk.transpose(2, 0, 1)
        np.multiply(buffer[:2], buffer[:2], out=buffer[2:4])
        np.multiply(buffer[0], buffer[1], out=buffer[4])
        flat = buffer.reshape(5 * rows, n)
        sums = columns[:, :rows]
        sums[:5] = (flat @ model.unit_weights).reshape(5, rows)
        sums[5:] = (flat @ model.masses).reshape(5, rows)
        sxx, syy, sxy, wxx, wyy, wxy, sx, sy, collinear = centred_moments(
            sums, count, model.total_mass, model.module_size, all_actuated, model.lambda3 != 0.0
        )
        batch = terms_from_moments(sxx, syy, sxy, wxx, wyy, wxy, model, collinear, sx, sy)
        stop = start + rows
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
