"""Exact optimum by branch-and-bound over shapes and mass assignments (``--method exact``).

The search space is the exhaustive baseline's (:mod:`.exhaustive`): one fixed polyomino per
orbit of the symmetry group that keeps the fitness (order 8 when sum Jx == sum Jy, else 4), times
the distinct assignments of the module classes to its cells (modules of equal mass, actuation and,
under the hover constraint, max thrust are interchangeable). A node is a shape with its first d
cells (outermost first) assigned; its children assign cell d one class each. A node is cut when an
upper bound of the fitness of every completion is below the incumbent (the best layout found), so
the result is the global optimum, certified: when the search ends the largest bound of an open
node is the incumbent itself.

**The bound.** With the mass centre c of a completion, q = p - c for every cell p, e the actuated
flag (1, 0 for a passive module) and m the mass of the module at p (cells, kg; moments scale by
l^2), the fitness depends on the unit-weight moments P = sum e [q]x [q]x^T and on J_S = J0 +
sum m (|q|^2 I - q q^T) (J0 the summed own inertias). For every unit direction r in the plane
(u = R r the direction of the torque axis, R the -90 degree rotation)

    lambda_min(D_bar D_bar^T) <= rho(r) = N_r / (J0_u + l^2 W_r)^2 * l^2,
    N_r = sum e (q.r)^2,  W_r = sum m (q.r)^2,  J0_u = u^T J0 u,

because lambda_min of the xy block J^-1 P J^-1 is min_u u^T P u / |J u|^2 and |J u| >= u^T J u
for a unit u (Cauchy-Schwarz); and lambda_min <= lambda_z = sum e |q|^2 / (J0z + l^2 sum m
|q|^2)^2 * l^2, the zz eigenvalue. Both are bounded over every completion of a node:

* the mass centre's projection t = c.r lies in [t_lo, t_hi]: the assigned part of sum m p.r is
  known and the remaining part is bounded by the rearrangement inequality (remaining masses in
  decreasing order against the remaining cells' p.r in increasing / decreasing order);
* W_r = sum m (p.r - t)^2 with t = c.r; on each of G sub-intervals I of [t_lo, t_hi] it is at
  least the minimum over I of the assigned part's quadratic in t plus the rearrangement minimum
  of the remaining masses against the remaining cells' squared distances to I;
* N_r on I is at most the maximum over I of the all-cells quadratic in t, less the passive
  cells' part bounded below the same way (the passive modules left sit on some of the remaining
  cells: at least the sum of that many smallest squared distances);
* so rho(r) <= max over the sub-intervals I of N_r,hi(I) l^2 / (J0_u + l^2 W_r,lo(I))^2, and
  lambda_z the same on the G x G sub-boxes of the mass-centre box.

With U the smallest of these bounds (lambda_z and K directions), L a lower bound of lambda_max
(lambda_z from the smallest N and the largest W of a completion: all about the shape centroid,
which bounds sum m |q|^2 from above; 0 with passive modules) and the hover energy at least
(M g)^2 / n_actuated (its minimum, module centroid at the mass centre), every completion has
fitness <= -lambda1 sqrt(max(1, L / U)) - lambda2 / U - lambda3 (M g)^2 / n_a (and -inf when
U <= 0: every completion under-actuated).
Cells whose assignment is left are enumerated once few remain (``_LEAF_CELLS``) and scored
exactly from their raw moment sums (:func:`fitness.fitness_from_raw_sums`), hover margins
(:func:`moment_sums.margins_from_sums`) only for layouts that would beat the incumbent.

Every bound is a true upper bound (tests compare it with the best completion by enumeration,
with heterogeneous masses, passive modules and lambda3 > 0); a node is cut only when its bound is
below the incumbent by more than a relative 1e-12, far above the rounding of either.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from modquad_common.geometry import GRAVITY
from modquad_common.structure import is_collinear, normalize_cells
from modquad_opt.errors import InfeasibleHoverError, SettingsError
from modquad_opt.model import polyomino
from modquad_opt.model.fitness import (
    evaluate_cells,
    fitness_from_raw_sums,
    FitnessModel,
    hover_margins_cells,
)
from modquad_opt.model.moment_sums import margins_from_sums, N_SUMS

from .exhaustive import xy_isotropic
from .optimizer import (
    Budget,
    BudgetTimer,
    OptimizerResult,
    Progress,
    ProgressCallback,
    StopReason,
    UNLIMITED,
)

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

#: Largest n the exact method accepts (polyomino enumeration is cached up to 12 cells).
MAX_MODULES = polyomino.MAX_CELLS
#: A node is cut when its bound is below the incumbent by more than this relative margin: far
#: above the rounding of the bound and of the fitness (~1e-15), far below any real difference.
CUT_MARGIN = 1e-12
#: Directions r of the xy-block bounds (equally spaced over 180 degrees; must be even so that x
#: and y are among them: the lambda_z bound uses their sub-intervals).
_DIRECTIONS = 4
#: The bound is computed in stages, each only for the nodes the previous ones did not cut:
#: (sub-intervals of the mass-centre range per direction, sub-intervals per axis of the
#: mass-centre box of the lambda_z bound). Finer is tighter and dearer (B^2 boxes); a cheap
#: first stage cuts most nodes.
_STAGES = ((2, 3), (4, 12))
#: Cells left when a node's completions are enumerated and scored exactly instead of bounded.
_LEAF_CELLS = 3
#: Batches between two progress reports.
_PROGRESS_EVERY = 16
#: Nodes per batch (the vectorised unit of work; bounds temporaries ~ batch x 40 x n floats).
_BATCH = 2048


@dataclass(frozen=True)
class ExactSettings:
    """Settings of the branch-and-bound exact method.

    Attributes
    ----------
    hover_constraint : bool
        Only layouts whose minimum-norm hover allocation keeps every module within its max thrust
        count (as ``ExhaustiveSettings.hover_constraint``). Default False.
    max_modules : int
        Largest n accepted, 1..``MAX_MODULES``.
    """

    hover_constraint: bool = False
    max_modules: int = MAX_MODULES

    def __post_init__(self) -> None:
        if not isinstance(self.hover_constraint, (bool, np.bool_)):
            raise SettingsError(f"hover_constraint must be a bool, got {self.hover_constraint!r}")
        if (
            not isinstance(self.max_modules, (int, np.integer))
            or isinstance(self.max_modules, bool)
            or not 1 <= self.max_modules <= MAX_MODULES
        ):
            raise SettingsError(
                f"max_modules must be an integer in 1..{MAX_MODULES}, got {self.max_modules!r}"
            )


@dataclass(frozen=True)
class _Classes:
    """Interchangeable module classes, heaviest first (so a repeat is a decreasing mass list)."""

    mass: FloatArray  # (C,) kg
    actuated: FloatArray  # (C,) 1.0 or 0.0
    max_thrust: FloatArray  # (C,) N
    count: IntArray  # (C,)
    members: tuple[IntArray, ...]  # 0-based module indices of each class, ascending

    @classmethod
    def of(cls, model: FitnessModel, hover_constraint: bool) -> _Classes:
        keys = [model.masses, model.actuated.astype(np.float64)]
        if hover_constraint:
            keys.append(model.max_thrusts)
        table = np.stack(keys, axis=1)
        unique, labels = np.unique(table, axis=0, return_inverse=True)
        labels = labels.reshape(-1)
        order = np.lexsort((unique[:, 1], -unique[:, 0]))  # heaviest first, actuated first
        members = tuple(np.flatnonzero(labels == k) for k in order)
        return cls(
            mass=unique[order, 0].copy(),
            actuated=unique[order, 1].copy(),
            max_thrust=np.array([model.max_thrusts[m[0]] for m in members]),
            count=np.array([m.size for m in members], dtype=np.int64),
            members=members,
        )


@dataclass(frozen=True)
class _Shapes:
    """Shape-only data of the shapes searched, cells ordered outermost first.

    ``cells`` (S, n, 2) int; ``x``, ``y`` (S, n) float; ``proj`` (S, K, n) p.r per direction;
    ``prefix`` (S, n + 1, 6) running sums of [1, x, y, x^2, y^2, xy] over the ordered cells.
    """

    cells: IntArray
    x: FloatArray
    y: FloatArray
    proj: FloatArray
    prefix: FloatArray

    @classmethod
    def of(cls, shapes: IntArray, directions: FloatArray) -> _Shapes:
        cells = np.asarray(shapes, dtype=np.int64)
        centre = cells.mean(axis=1, keepdims=True)
        spread = np.sum((cells - centre) ** 2, axis=2)
        # outermost first (their masses weigh most in every moment), ties by position
        order = np.lexsort((cells[..., 1], cells[..., 0], -spread), axis=1)
        cells = np.take_along_axis(cells, order[..., None], axis=1)
        x = cells[..., 0].astype(np.float64)
        y = cells[..., 1].astype(np.float64)
        proj = (
            x[:, None, :] * directions[None, :, 0, None]
            + y[:, None, :] * directions[None, :, 1, None]
        )
        terms = np.stack([np.ones_like(x), x, y, x * x, y * y, x * y], axis=2)
        prefix = np.concatenate([np.zeros((x.shape[0], 1, 6)), np.cumsum(terms, axis=1)], axis=1)
        return cls(cells, x, y, proj, prefix)


@dataclass
class _Batch:
    """Nodes of one depth d: shape index (F,), classes of the first d cells (F, d), counts of
    each class left (F, C), assigned unit-weight sums [sum e, e x, e y, e x^2, e y^2, e xy] and
    mass sums [sum m, m x, ...] (F, 6) each, and the node bounds (F,).
    """

    depth: int
    shape: IntArray
    assign: npt.NDArray[np.int8]
    counts: npt.NDArray[np.int16]
    unit: FloatArray
    mass: FloatArray
    bound: FloatArray

    def __len__(self) -> int:
        return int(self.shape.shape[0])

    def take(self, rows: npt.ArrayLike) -> _Batch:
        rows = np.asarray(rows)
        return _Batch(
            self.depth,
            self.shape[rows],
            self.assign[rows],
            self.counts[rows],
            self.unit[rows],
            self.mass[rows],
            self.bound[rows],
        )


class _Problem:
    """The model, classes, shapes and directions of one run, and the bound of a batch."""

    def __init__(self, model: FitnessModel, settings: ExactSettings, shapes: IntArray) -> None:
        self.model = model
        self.n = model.n
        self.hover = bool(settings.hover_constraint)
        self.classes = _Classes.of(model, self.hover)
        angles = np.pi * np.arange(_DIRECTIONS) / _DIRECTIONS
        self.directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        self.directions[np.abs(self.directions) < 1e-15] = 0.0
        self.shapes = _Shapes.of(shapes, self.directions)
        own = model.own_inertia
        # J0_u = u^T J0 u with u = R r, R the -90 degree rotation: Jx r_y^2 + Jy r_x^2.
        self.own_dir = own[0] * self.directions[:, 1] ** 2 + own[1] * self.directions[:, 0] ** 2
        self.own = own
        self.l2 = model.module_size**2
        self.total_mass = model.total_mass
        self.all_actuated = model.n_actuated == model.n
        self.energy_floor = (
            model.lambda3 * (model.total_mass * GRAVITY) ** 2 / model.n_actuated
            if model.lambda3 != 0.0
            else 0.0
        )

    # -- nodes ----------------------------------------------------------------------------

    def roots(self, cut: float, timer: BudgetTimer | None = None) -> _Batch:
        """Every shape, bounded in chunks (stopping early, with bound +inf left, if ``timer``
        runs out).
        """
        count = self.shapes.cells.shape[0]
        batch = _Batch(
            0,
            np.arange(count),
            np.zeros((count, 0), dtype=np.int8),
            np.repeat(self.classes.count[None].astype(np.int16), count, axis=0),
            np.zeros((count, 6)),
            np.zeros((count, 6)),
            np.full(count, np.inf),
        )
        for start in range(0, count, _BATCH):
            if timer is not None and start > 0 and timer.exhausted() is not None:
                break
            rows = np.arange(start, min(start + _BATCH, count))
            batch.bound[rows] = self.bound(batch.take(rows), cut)
        return batch

    def children(self, batch: _Batch) -> _Batch:
        """Every child of every node (cell d assigned one class with modules left)."""
        parent, cls = np.nonzero(batch.counts > 0)
        d = batch.depth
        shape = batch.shape[parent]
        x = self.shapes.x[shape, d]
        y = self.shapes.y[shape, d]
        terms = np.stack([np.ones_like(x), x, y, x * x, y * y, x * y], axis=1)
        counts = batch.counts[parent].copy()
        counts[np.arange(parent.size), cls] -= 1
        child = _Batch(
            d + 1,
            shape,
            np.concatenate([batch.assign[parent], cls[:, None].astype(np.int8)], axis=1),
            counts,
            batch.unit[parent] + terms * self.classes.actuated[cls, None],
            batch.mass[parent] + terms * self.classes.mass[cls, None],
            np.empty(parent.size),
        )
        return child

    def _remaining_masses(self, counts: npt.NDArray[np.int16], left: int) -> FloatArray:
        """(F, left) masses of the modules left, in decreasing order."""
        cumulative = np.cumsum(counts, axis=1)  # (F, C)
        slot = np.arange(left)
        cls = np.sum(cumulative[:, None, :] <= slot[None, :, None], axis=2)  # (F, left)
        return self.classes.mass[cls]

    # -- the bound ------------------------------------------------------------------------

    def bound(self, batch: _Batch, cut: float) -> FloatArray:
        """Upper bound (F,) of the fitness of every completion of every node (module docstring),
        refined stage by stage (``_STAGES``) for the nodes not yet below ``cut``, in chunks.
        """
        bound = np.full(len(batch), np.inf)
        for intervals, boxes in _STAGES:
            open_rows = np.flatnonzero(bound >= cut)
            for start in range(0, open_rows.size, _BATCH):
                rows = open_rows[start : start + _BATCH]
                stage = self._bound(batch.take(rows), intervals, boxes)
                bound[rows] = np.minimum(bound[rows], stage)
        return bound

    def _bound(self, batch: _Batch, intervals: int, boxes: int) -> FloatArray:
        """One stage of :meth:`bound` with the given sub-interval counts."""
        n, d = self.n, batch.depth
        left = n - d
        shapes = self.shapes
        s = batch.shape
        mass_left = self._remaining_masses(batch.counts, left)  # (F, R) decreasing
        total = self.total_mass
        proj = shapes.proj[s][:, :, d:]  # (F, K, R)
        proj_all = shapes.proj[s]  # (F, K, n)
        dirs = self.directions
        cos, sin = dirs[:, 0], dirs[:, 1]
        msum = batch.mass
        # assigned mass part of sum m p.r, sum m (p.r)^2, per direction (F, K)
        a0 = msum[:, 0:1]
        a1 = msum[:, 1:2] * cos + msum[:, 2:3] * sin
        a2 = msum[:, 3:4] * cos**2 + msum[:, 4:5] * sin**2 + 2.0 * msum[:, 5:6] * cos * sin
        ascending = np.sort(proj, axis=2)
        rem_lo = np.einsum("fkr,fr->fk", ascending, mass_left)
        rem_hi = np.einsum("fkr,fr->fk", ascending[:, :, ::-1], mass_left)
        t_lo = (a1 + rem_lo) / total
        t_hi = (a1 + rem_hi) / total
        fractions = np.linspace(0.0, 1.0, intervals + 1)
        edges = t_lo[..., None] + (t_hi - t_lo)[..., None] * fractions  # (F, K, G+1)
        lo, hi = edges[..., :-1], edges[..., 1:]  # (F, K, G)
        # squared distance of each remaining cell's p.r to each sub-interval (F, K, G, R)
        gap = _gap(proj[:, :, None, :], lo[..., None], hi[..., None])
        dist2 = np.sort(gap * gap, axis=3)
        w_rem = np.einsum("fkgr,fr->fkg", dist2, mass_left)
        # the assigned part a2 - 2 a1 t + a0 t^2, at its minimum over each sub-interval
        w_lo = _quadratic_minimum(a0, a1, a2, lo, hi) + w_rem
        # all cells' unit quadratic b2 - 2 b1 t + n t^2, its maximum over each sub-interval
        b1 = proj_all.sum(axis=2)
        b2 = np.sum(proj_all * proj_all, axis=2)

        def all_cells(t: FloatArray) -> FloatArray:
            return b2[..., None] - 2.0 * b1[..., None] * t + n * t * t

        def all_cells_xy(t: FloatArray) -> FloatArray:
            return b2[:, [kx, ky], None] - 2.0 * b1[:, [kx, ky], None] * t + n * t * t

        kx, ky = 0, _DIRECTIONS // 2
        n_hi = np.maximum(all_cells(lo), all_cells(hi))
        if not self.all_actuated:
            n_hi = n_hi - self._passive_floor(batch, dist2, lo, hi, cos, sin)
        rho = n_hi * self.l2 / (self.own_dir[None, :, None] + self.l2 * w_lo) ** 2
        rho_hi = rho.max(axis=2)  # (F, K)
        # lambda_z on the G x G boxes of the x (k = 0) and y (k = K/2) sub-intervals
        kx, ky = 0, _DIRECTIONS // 2
        box = np.linspace(0.0, 1.0, boxes + 1)
        box_edges = t_lo[:, [kx, ky], None] + (t_hi - t_lo)[:, [kx, ky], None] * box  # (F, 2, B+1)
        box_lo, box_hi = box_edges[..., :-1], box_edges[..., 1:]
        wz = self._box_minimum(mass_left, batch, box_lo, box_hi)
        # sum e |q|^2 = N_x + N_y: the sum of their bounds on the two sub-intervals
        n_box = np.maximum(all_cells_xy(box_lo), all_cells_xy(box_hi))  # (F, 2, B)
        if not self.all_actuated:
            n_box = n_box - self._passive_floor_box(batch, box_lo, box_hi)
        nz = n_box[:, 0, :, None] + n_box[:, 1, None, :]
        lam_z_hi = np.max(nz * self.l2 / (self.own[2] + self.l2 * wz) ** 2, axis=(1, 2))  # (F,)
        upper = np.minimum(lam_z_hi, rho_hi.min(axis=1))
        lower = self._largest_eigenvalue_floor(batch, mass_left, proj, t_lo, t_hi, b1, b2)
        model = self.model
        # upper <= 0: lambda_min = 0 in every completion, i.e. all of them are under-actuated
        positive = upper > 0.0
        safe = np.where(positive, upper, 1.0)
        condition = np.sqrt(np.maximum(1.0, lower / safe))
        bound = -model.lambda1 * condition - model.lambda2 / safe - self.energy_floor
        return np.where(positive, bound, -np.inf)

    def _box_minimum(
        self, mass_left: FloatArray, batch: _Batch, lo: FloatArray, hi: FloatArray
    ) -> FloatArray:
        """Lower bound (F, B, B) of sum m |p - c|^2 for c in each box I_x x I_y; ``lo``, ``hi``
        (F, 2, B) are the x and y sub-intervals.
        """
        d = batch.depth
        shapes = self.shapes
        s = batch.shape
        x = shapes.x[s, d:]
        y = shapes.y[s, d:]
        gx = _gap(x[:, None, :], lo[:, 0, :, None], hi[:, 0, :, None])  # (F, B, R)
        gy = _gap(y[:, None, :], lo[:, 1, :, None], hi[:, 1, :, None])
        box = gx[:, :, None, :] ** 2 + gy[:, None, :, :] ** 2  # (F, B, B, R)
        box = np.sort(box, axis=3)
        rem = np.einsum("fijr,fr->fij", box, mass_left)
        msum = batch.mass
        qx = _quadratic_minimum(msum[:, 0], msum[:, 1], msum[:, 3], lo[:, 0], hi[:, 0])
        qy = _quadratic_minimum(msum[:, 0], msum[:, 2], msum[:, 4], lo[:, 1], hi[:, 1])
        return np.maximum(qx[:, :, None] + qy[:, None, :] + rem, 0.0)

    def _passive_floor_box(self, batch: _Batch, lo: FloatArray, hi: FloatArray) -> FloatArray:
        """Lower bound (F, 2, B) of sum over passive cells of (x - t)^2 (and (y - t)^2), t in
        each x (y) sub-interval: the x and y parts of the passive floor of sum e |q|^2.
        """
        d = batch.depth
        passive = self.shapes.prefix[batch.shape, d] - batch.unit
        qx = _quadratic_minimum(passive[:, 0], passive[:, 1], passive[:, 3], lo[:, 0], hi[:, 0])
        qy = _quadratic_minimum(passive[:, 0], passive[:, 2], passive[:, 4], lo[:, 1], hi[:, 1])
        s = batch.shape
        x = self.shapes.x[s, d:]
        y = self.shapes.y[s, d:]
        gx = np.sort(_gap(x[:, None, :], lo[:, 0, :, None], hi[:, 0, :, None]) ** 2, axis=2)
        gy = np.sort(_gap(y[:, None, :], lo[:, 1, :, None], hi[:, 1, :, None]) ** 2, axis=2)
        left = self._passive_left(batch)
        return np.stack([qx + _smallest_sum(gx, left), qy + _smallest_sum(gy, left)], axis=1)

    def _passive_left(self, batch: _Batch) -> IntArray:
        """Passive modules not yet placed, (F,)."""
        passive = (self.classes.actuated == 0.0).astype(np.int64)
        return (batch.counts.astype(np.int64) @ passive).astype(np.int64)

    def _passive_floor(
        self,
        batch: _Batch,
        dist2: FloatArray,
        lo: FloatArray,
        hi: FloatArray,
        cos: FloatArray,
        sin: FloatArray,
    ) -> FloatArray:
        """Lower bound (F, K, G) of sum over passive cells of (p.r - t)^2, t in each interval;
        ``dist2`` (F, K, G, R) the sorted squared distances of the remaining cells.
        """
        d = batch.depth
        # assigned passive sums = all assigned cells - assigned actuated ones
        passive = self.shapes.prefix[batch.shape, d] - batch.unit  # (F, 6)
        a1 = passive[:, 1:2] * cos + passive[:, 2:3] * sin
        a2 = (
            passive[:, 3:4] * cos**2 + passive[:, 4:5] * sin**2 + 2.0 * passive[:, 5:6] * cos * sin
        )
        assigned = _quadratic_minimum(passive[:, :1], a1, a2, lo, hi)
        # passive modules left sit on some remaining cells: the smallest squared distances
        return assigned + _smallest_sum(dist2, self._passive_left(batch))

    def _largest_eigenvalue_floor(
        self,
        batch: _Batch,
        mass_left: FloatArray,
        proj: FloatArray,
        t_lo: FloatArray,
        t_hi: FloatArray,
        b1: FloatArray,
        b2: FloatArray,
    ) -> FloatArray:
        """Lower bound (F,) of lambda_max over the completions (lambda_z and the xy block)."""
        n = self.n
        if not self.all_actuated:
            return np.zeros(len(batch))  # (a lower bound; the condition term then gives 1)
        msum = batch.mass
        shapes = self.shapes
        s = batch.shape
        d = batch.depth
        # sum m |p - g|^2 about the shape centroid g bounds sum m |p - c|^2 from above
        full = shapes.prefix[s, n]
        gx, gy = full[:, 1] / n, full[:, 2] / n
        rx = shapes.x[s, d:] - gx[:, None]
        ry = shapes.y[s, d:] - gy[:, None]
        rem = np.sum(np.sort(rx * rx + ry * ry, axis=1)[:, ::-1] * mass_left, axis=1)
        assigned = (
            msum[:, 3]
            - 2 * gx * msum[:, 1]
            + gx * gx * msum[:, 0]
            + msum[:, 4]
            - 2 * gy * msum[:, 2]
            + gy * gy * msum[:, 0]
        )
        wz_hi = assigned + rem
        # sum_all |p - c|^2 >= its minimum n |g - c|^2 + S over the mass-centre box
        kx, ky = 0, _DIRECTIONS // 2
        dx = np.maximum(np.maximum(t_lo[:, kx] - gx, gx - t_hi[:, kx]), 0.0)
        dy = np.maximum(np.maximum(t_lo[:, ky] - gy, gy - t_hi[:, ky]), 0.0)
        spread = b2[:, kx] - b1[:, kx] ** 2 / n + b2[:, ky] - b1[:, ky] ** 2 / n
        nz_lo = spread + n * (dx * dx + dy * dy)
        lam_z = nz_lo * self.l2 / (self.own[2] + self.l2 * wz_hi) ** 2
        return lam_z


def _gap(value: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Distance of ``value`` to the interval [lo, hi] (broadcast), >= 0."""
    return np.maximum(np.maximum(lo - value, value - hi), 0.0)


def _quadratic_minimum(
    a0: FloatArray, a1: FloatArray, a2: FloatArray, lo: FloatArray, hi: FloatArray
) -> FloatArray:
    """Minimum over t in [lo, hi] of a2 - 2 a1 t + a0 t^2 = sum w (v - t)^2 (a0 = sum w >= 0,
    a1 = sum w v, a2 = sum w v^2; a0 .. a2 broadcast against (..., G) intervals), >= 0.
    """
    a0, a1, a2 = (np.asarray(v)[..., None] for v in (a0, a1, a2))
    with np.errstate(divide="ignore", invalid="ignore"):
        centre = np.where(a0 > 0, a1 / np.where(a0 > 0, a0, 1.0), 0.0)
    t = np.clip(centre, lo, hi)
    return np.maximum(a2 - 2.0 * a1 * t + a0 * t * t, 0.0)


def _smallest_sum(ascending: FloatArray, count: IntArray) -> FloatArray:
    """Sum of the first ``count[f]`` entries along the last axis of ``ascending`` (F, ..., R)."""
    cumulative = np.concatenate(
        [np.zeros(ascending.shape[:-1] + (1,)), np.cumsum(ascending, axis=-1)], axis=-1
    )
    index = count.reshape((-1,) + (1,) * (ascending.ndim - 1))
    index = np.broadcast_to(index, ascending.shape[:-1] + (1,))
    return np.take_along_axis(cumulative, index, axis=-1)[..., 0]


# ---------------------------------------------------------------------------------------------
# The search.


@dataclass
class _Incumbent:
    fitness: float
    cells: IntArray | None

    def cut(self) -> float:
        """Nodes whose bound is below this cannot hold a better layout."""
        if not np.isfinite(self.fitness):
            return -np.inf
        return self.fitness - CUT_MARGIN * abs(self.fitness)


def _complete(problem: _Problem, batch: _Batch) -> _Batch:
    """Every completion of every node (the last cells enumerated without bounds)."""
    while batch.depth < problem.n:
        batch = problem.children(batch)
    return batch


def _module_cells(problem: _Problem, leaves: _Batch) -> IntArray:
    """Cells (P, n, 2) of each module: class c's members take its cells in cell order."""
    n = problem.n
    key = leaves.assign.astype(np.int64) * n + np.arange(n)
    by_class = np.argsort(key, axis=1, kind="stable")  # cell order grouped by class
    modules = np.concatenate(problem.classes.members)  # module at each sorted slot
    cells = problem.shapes.cells[leaves.shape]  # (P, n, 2) in cell order
    out = np.empty_like(cells)
    rows = np.arange(cells.shape[0])[:, None]
    out[rows, modules[None, :]] = cells[rows, by_class]
    return out


def _score_leaves(problem: _Problem, batch: _Batch, incumbent: _Incumbent) -> int:
    """Score every completion of the nodes exactly; update the incumbent. Returns the count."""
    leaves = _complete(problem, batch)
    sums = np.concatenate([leaves.unit[:, 1:], leaves.mass[:, 1:]], axis=1)
    assert sums.shape[1] == N_SUMS
    values = fitness_from_raw_sums(sums, problem.model).fitness
    better = np.flatnonzero(values > incumbent.fitness)
    if better.size == 0:
        return len(leaves)
    better = better[np.argsort(-values[better], kind="stable")]
    for start in range(0, better.size, 256):
        rows = better[start : start + 256]
        chosen = rows[:1]
        cells = _module_cells(problem, leaves.take(rows))
        if problem.hover:
            margins = margins_from_sums(
                sums[rows], cells[..., 0].astype(float), cells[..., 1].astype(float), problem.model
            )
            ok = np.flatnonzero(margins >= 0.0)
            if ok.size == 0:
                continue
            chosen = rows[ok[:1]]
            cells = cells[ok[:1]]
        incumbent.fitness = float(values[chosen[0]])
        incumbent.cells = cells[0].copy()
        break
    return len(leaves)


def _split(batch: _Batch) -> list[_Batch]:
    """Chunks of at most _BATCH nodes, best bound last (popped first from the stack)."""
    order = np.argsort(batch.bound, kind="stable")  # ascending: the best chunk ends up last
    return [batch.take(order[k : k + _BATCH]) for k in range(0, len(batch), _BATCH)]


def run_exact(
    model: FitnessModel,
    settings: ExactSettings,
    rng: np.random.Generator,
    budget: Budget = UNLIMITED,
    progress: ProgressCallback | None = None,
) -> OptimizerResult:
    """The certified global optimum of the fitness over all planar layouts (module docstring).

    Parameters
    ----------
    model : FitnessModel
        Passive modules and lambda3 are supported.
    settings : ExactSettings
    rng : numpy Generator
        Seeds the default optimizer whose layout is the first incumbent (it only speeds the
        search up: the optimum found does not depend on it, up to layouts of equal fitness).
    budget : Budget
        Started at the call (the incumbent's search included); checked between batches of nodes.
    progress : callable or None
        Called with a :class:`Progress` every few batches and at the end: ``generation`` =
        nodes bounded so far, ``best_fitness`` = the incumbent, ``upper_bound`` = the largest
        bound still open (no layout is fitter).

    Returns
    -------
    OptimizerResult
        ``cells`` (n, 2), module 1 at (0, 0), and ``fitness`` of the best layout;
        ``evaluations`` = layouts scored exactly (the incumbent's search included);
        ``generations`` = nodes bounded; ``upper_bound`` = the certified bound: equal to
        ``fitness`` when ``stopped_by`` is "complete" (the global optimum), above it after
        "time_limit" / "cancelled" (the certified gap). Fitness -inf when no layout qualifies
        (n < 3 or fewer than 3 actuated modules, or none can hover under the constraint).

    Raises
    ------
    SettingsError
        More than ``settings.max_modules`` modules.
    """
    from .iterated_local_search import LocalSearchSettings, run_iterated_local_search

    timer = budget.start()
    if model.n > settings.max_modules:
        raise SettingsError(
            f"the exact method takes at most max_modules = {settings.max_modules} modules, "
            f"got {model.n}"
        )
    start: IntArray | None = None
    evaluations = 0
    if model.n >= 3 and model.n_actuated >= 3:
        remaining = 0.0
        if budget.time_limit > 0:
            remaining = max(budget.time_limit - timer.elapsed(), 1e-9)
        try:
            warm = run_iterated_local_search(
                model,
                LocalSearchSettings(hover_constraint=bool(settings.hover_constraint)),
                rng,
                Budget(remaining, budget.should_stop, budget.clock),
            )
            start, evaluations = warm.cells, warm.evaluations
        except InfeasibleHoverError:
            pass  # no feasible incumbent: the search starts from none
    result = _search(model, settings, timer, progress, start)
    return replace(result, evaluations=result.evaluations + evaluations)


def _search(
    model: FitnessModel,
    settings: ExactSettings,
    timer: BudgetTimer,
    progress: ProgressCallback | None,
    incumbent_cells: IntArray | None,
) -> OptimizerResult:
    """The branch-and-bound from an optional incumbent layout (see :func:`run_exact`)."""
    n = model.n
    order = 8 if xy_isotropic(model) else 4
    shapes, _ = polyomino.orbit_representatives(n, order)
    shapes = shapes[~np.atleast_1d(is_collinear(shapes))]
    chain = np.stack([np.arange(n), np.zeros(n, dtype=np.int64)], axis=1)
    if shapes.shape[0] == 0 or model.n_actuated < 3:  # every layout is collinear
        return OptimizerResult(
            chain, -np.inf, 0, 0, (-np.inf,), (chain,), StopReason.COMPLETE, -np.inf
        )
    incumbent = _Incumbent(-np.inf, None)
    if incumbent_cells is not None:
        value = float(evaluate_cells(incumbent_cells, model).fitness[0])
        feasible = not settings.hover_constraint or bool(
            hover_margins_cells(incumbent_cells, model)[0] >= 0.0
        )
        if feasible and np.isfinite(value):
            incumbent = _Incumbent(value, np.array(incumbent_cells, dtype=np.int64))
    problem = _Problem(model, settings, shapes)
    roots = problem.roots(incumbent.cut(), timer)
    nodes = len(roots)
    stack = _split(roots.take(np.flatnonzero(roots.bound >= incumbent.cut())))
    evaluations = 0
    stopped_by = StopReason.COMPLETE
    steps = 0
    history = [incumbent.fitness]
    while stack:
        reason = timer.exhausted()
        if reason is not None:
            stopped_by = reason
            break
        batch = stack.pop()
        batch = batch.take(np.flatnonzero(batch.bound >= incumbent.cut()))
        if len(batch) == 0:
            continue
        if n - batch.depth <= _LEAF_CELLS:
            evaluations += _score_leaves(problem, batch, incumbent)
        else:
            child = problem.children(batch)
            child.bound = problem.bound(child, incumbent.cut())
            nodes += len(child)
            keep = np.flatnonzero(child.bound >= incumbent.cut())
            if keep.size:
                stack.extend(_split(child.take(keep)))
        steps += 1
        if progress is not None and steps % _PROGRESS_EVERY == 0:
            history.append(incumbent.fitness)
            bound = _open_bound(stack, incumbent)
            progress(Progress(nodes, incumbent.fitness, evaluations, timer.elapsed(), bound))
    upper = _open_bound(stack, incumbent)
    cells = chain if incumbent.cells is None else normalize_cells(incumbent.cells)
    fitness = incumbent.fitness
    if np.isfinite(fitness):
        # Report the fitness by the shared evaluator (agrees with the raw-sum form to ~1e-15).
        fitness = float(evaluate_cells(cells, model).fitness[0])
        upper = max(upper, fitness) if stack else fitness
    # the incumbents' raw-sum values may differ from the final evaluation in the last bits
    history = [min(value, fitness) for value in history] + [fitness]
    if progress is not None:
        progress(Progress(nodes, fitness, evaluations, timer.elapsed(), upper))
    return OptimizerResult(
        cells=cells,
        fitness=fitness,
        evaluations=evaluations,
        generations=nodes,
        best_fitness_history=tuple(history),
        best_cells_history=(cells,) * len(history),
        stopped_by=stopped_by,
        upper_bound=upper,
    )


def _open_bound(stack: list[_Batch], incumbent: _Incumbent) -> float:
    """The largest bound still open: no layout is fitter than this (or than the incumbent)."""
    bounds = [float(b.bound.max()) for b in stack if len(b)]
    return max([incumbent.fitness, *bounds])
