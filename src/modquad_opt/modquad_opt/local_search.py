"""Default structure optimizer: iterated local search over grid layouts with O(1) move deltas.

The fitness (``fitness.py``) of a layout depends only on ten raw moment sums of the cells,

    unit weight:  sum x, sum y, sum x^2, sum y^2, sum xy
    mass weight:  sum m x, sum m y, sum m x^2, sum m y^2, sum m xy       (cells, kg cells^2)

(the module inertias enter only through their layout-independent total). A neighbour of a layout
changes a few terms of these sums, so a whole neighbourhood is scored in one vectorised call of
``fitness.terms_from_moments`` without building any candidate layout:

* **swap** two modules of different mass between their cells (the cell set, hence every unit
  sum, is unchanged; O(n^2) pairs);
* **move** one module to a free cell on the perimeter, keeping the layout edge-connected: the
  module must not be an articulation point of the cell graph and the new cell must touch another
  module.

Steepest ascent over both neighbourhoods runs first from the best of a few compact starts (the
n grid cells nearest to a centre, heaviest modules innermost: the fitness rewards a small
mass-weighted spread relative to the unit-weighted one). Every further descent starts, with
probability ``restart_probability``, from a randomised compact layout (random centre, aspect
ratio, orientation and noise), else from the best layout after a kick of ``kick_size`` random
swaps/moves; the best layout is kept (iterated local search with restarts). Kicks alone mostly
fall back into the same basin; restarts reach other near-disc shapes, which is where the
remaining gains are. The run stops after ``max_stall_descents`` descents without improvement.
Removable modules (for moves) are found by a vectorised 8-neighbourhood test with an exact
``scipy.ndimage.label`` check where the local test cannot decide.

Hover constraint. The minimum-norm hover allocation ``f_i = a + b x_i + c y_i`` (see
``fitness.hover_thrusts_cells``) solves a 3x3 system whose matrix holds the unit sums and whose
right side holds the mass centre, so its margin is also scored per candidate from the sums. With
``hover_constraint`` on, layouts are ranked lexicographically: any hover-feasible layout beats
any infeasible one, infeasible ones by margin, feasible ones by fitness. If no feasible layout is
found :class:`InfeasibleHoverError` is raised.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from .errors import ModquadError, SettingsError
from .fitness import GRAVITY, FitnessModel, terms_from_moments, evaluate_cells, hover_margins_cells
from .optimizer import Budget, OptimizerResult, Progress, ProgressCallback

IntArray = npt.NDArray[np.int64]

# Randomised restarts: noise (cells^2) added to squared distances, and the log-normal spread of
# the aspect ratio; chosen on case1/case2 (benchmarks/bench_default.py) for diverse good basins.
_RESTART_NOISE = 1.5
_RESTART_ASPECT_SIGMA = 0.5

# Column order of the raw sums vector (see module docstring).
_SX, _SY, _SXX, _SYY, _SXY, _MX, _MY, _MXX, _MYY, _MXY = range(10)


class InfeasibleHoverError(ModquadError):
    """No layout was found whose minimum-norm hover allocation stays within every module's
    max thrust. ``best_cells`` holds the layout of largest (negative) margin ``best_margin`` (N)."""

    def __init__(self, message: str, best_cells: IntArray, best_margin: float) -> None:
        super().__init__(message)
        self.best_cells = best_cells
        self.best_margin = best_margin


@dataclass(frozen=True)
class DefaultSettings:
    """Settings of :func:`run_default`.

    Attributes
    ----------
    max_stall_descents : int
        Stop after this many descents in a row (each from a restart or a kick) that did not
        improve the best layout (default 20; >= 0; 0 = one steepest ascent from the compact start).
    restart_probability : float
        Probability that a descent starts from a fresh randomised compact layout rather than from
        a kick of the best layout (default 0.8; in [0, 1]).
    kick_size : int
        Random swaps/moves applied per kick (default 3; >= 1).
    max_rounds : int
        Hard cap on improvement rounds (one neighbourhood scan each; default 100000; >= 1).
    hover_constraint : bool
        Only return layouts whose minimum-norm hover thrusts stay within every module's
        max_thrust (default True; raises :class:`InfeasibleHoverError` if none is found).
    target_fitness : float or None
        Stop as soon as the best (feasible) fitness reaches this value (``stopped_by =
        "target"``); None (default) = no target.
    """

    max_stall_descents: int = 20
    restart_probability: float = 0.8
    kick_size: int = 3
    max_rounds: int = 100_000
    hover_constraint: bool = True
    target_fitness: Optional[float] = None

    def __post_init__(self) -> None:
        p = self.restart_probability
        if isinstance(p, bool) or not isinstance(p, (int, float, np.floating, np.integer)) or not 0.0 <= p <= 1.0:
            raise SettingsError(f"DefaultSettings.restart_probability must be in [0, 1], got {p!r}")
        for name, low in (("max_stall_descents", 0), ("kick_size", 1), ("max_rounds", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise SettingsError(f"DefaultSettings.{name} must be an integer >= {low}, got {value!r}")
        if not isinstance(self.hover_constraint, (bool, np.bool_)):
            raise SettingsError(f"DefaultSettings.hover_constraint must be a bool, got {self.hover_constraint!r}")
        if self.target_fitness is not None:
            target = self.target_fitness
            if isinstance(target, bool) or not isinstance(target, (int, float, np.floating, np.integer)) or np.isnan(target):
                raise SettingsError(f"DefaultSettings.target_fitness must be a number or None, got {target!r}")


# ---------------------------------------------------------------------------------------------
# Layout geometry helpers.


def _square_of_cells(radius: int) -> IntArray:
    """All cells (x, y) with |x|, |y| <= radius, (m, 2): the candidates of a compact layout."""
    grid = np.arange(-radius, radius + 1)
    xs, ys = np.meshgrid(grid, grid, indexing="ij")
    return np.stack([xs.ravel(), ys.ravel()], axis=1)


def compact_layout(masses: npt.ArrayLike, centre: tuple[float, float] = (0.0, 0.0)) -> IntArray:
    """A compact layout: the n cells nearest to ``centre`` (cells), heaviest modules innermost.

    Ties in distance are broken by angle, so the layout is deterministic and edge-connected
    (a set of cells within a radius of a point, plus a contiguous arc of the next ring).

    Returns
    -------
    cells : int array (n, 2); ``cells[i]`` is the cell of module i.
    """
    masses = np.asarray(masses, dtype=np.float64)
    n = masses.shape[0]
    radius = int(np.ceil(np.sqrt(n))) + 2
    pool = _square_of_cells(radius)
    dx = pool[:, 0] - centre[0]
    dy = pool[:, 1] - centre[1]
    order = np.lexsort((np.arctan2(dy, dx), np.round(dx * dx + dy * dy, 9)))
    chosen = pool[order[:n]]
    cells = np.empty((n, 2), dtype=np.int64)
    cells[np.argsort(-masses, kind="stable")] = chosen
    return cells


def random_compact_layout(masses: npt.ArrayLike, rng: np.random.Generator) -> IntArray:
    """A randomised compact layout (a restart of the search): the n cells of smallest noisy
    elliptic distance to a random centre (aspect ratio exp(N(0, 0.5^2)), random orientation),
    modules assigned by mass to the cells nearest their centroid, with noise. Falls back to the
    noise-free disc when the noise leaves the cells disconnected.

    Returns
    -------
    cells : int array (n, 2)
    """
    masses = np.asarray(masses, dtype=np.float64)
    n = masses.shape[0]
    radius = int(np.ceil(np.sqrt(n))) + 3
    pool = _square_of_cells(radius)
    centre = rng.random(2)
    aspect = float(np.exp(_RESTART_ASPECT_SIGMA * rng.standard_normal()))
    angle = float(rng.random() * np.pi)
    u = np.cos(angle) * (pool[:, 0] - centre[0]) + np.sin(angle) * (pool[:, 1] - centre[1])
    v = -np.sin(angle) * (pool[:, 0] - centre[0]) + np.cos(angle) * (pool[:, 1] - centre[1])
    base = u * u * aspect + v * v / aspect
    chosen = pool[np.argsort(base + _RESTART_NOISE * rng.random(pool.shape[0]), kind="stable")[:n]]
    if not _connected(chosen):
        chosen = pool[np.argsort(base, kind="stable")[:n]]
    spread = ((chosen - chosen.mean(axis=0)) ** 2).sum(axis=1) + _RESTART_NOISE * rng.random(n)
    cells = np.empty((n, 2), dtype=np.int64)
    cells[np.argsort(-masses, kind="stable")] = chosen[np.argsort(spread, kind="stable")]
    return cells


def _connected(cells: IntArray) -> bool:
    index = {c: i for i, c in enumerate(map(tuple, cells.tolist()))}
    seen = {tuple(cells[0].tolist())}
    stack = [tuple(cells[0].tolist())]
    while stack:
        x, y = stack.pop()
        for c in ((x + 1, y), (x, y + 1), (x - 1, y), (x, y - 1)):
            if c in index and c not in seen:
                seen.add(c)
                stack.append(c)
    return len(seen) == len(index)


# 8-neighbourhood ring, counter-clockwise from +x: E, NE, N, NW, W, SW, S, SE.
_RING = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))


def _locally_removable_table() -> np.ndarray:
    """For each 8-bit ring occupancy code: are the occupied edge neighbours (even bits) one
    group when joined through occupied corners (odd bits)? Then removing the centre cannot
    disconnect the layout. Codes with no edge neighbour cannot occur in a connected layout."""
    table = np.zeros(256, dtype=bool)
    for code in range(256):
        bits = [(code >> k) & 1 for k in range(8)]
        edges = [k for k in (0, 2, 4, 6) if bits[k]]
        links = sum(1 for k in (0, 2, 4, 6) if bits[k] and bits[(k + 1) % 8] and bits[(k + 2) % 8])
        groups = len(edges) - links if links < 4 else 1
        table[code] = len(edges) >= 1 and groups <= 1
    return table


_LOCALLY_REMOVABLE = _locally_removable_table()


def _raw_sums(cells: IntArray, masses: np.ndarray) -> np.ndarray:
    x = cells[:, 0].astype(np.float64)
    y = cells[:, 1].astype(np.float64)
    feats = np.stack([x, y, x * x, y * y, x * y])  # (5, n)
    return np.concatenate([feats.sum(axis=1), feats @ masses])


# ---------------------------------------------------------------------------------------------
# Neighbourhood scoring from raw sums.


@dataclass(frozen=True)
class _Scores:
    fitness: np.ndarray  # (P,)
    margin: Optional[np.ndarray]  # (P,) N, or None when not computed


def _fitness_from_sums(sums: np.ndarray, model: FitnessModel, collinear) -> np.ndarray:
    """Fitness of candidates given raw sums (P, 10) in cells (see module docstring)."""
    n = float(model.n)
    mass = model.total_mass
    l2 = model.module_size**2
    mx = sums[:, _MX] / mass
    my = sums[:, _MY] / mass
    sxx = (sums[:, _SXX] - 2 * mx * sums[:, _SX] + n * mx * mx) * l2
    syy = (sums[:, _SYY] - 2 * my * sums[:, _SY] + n * my * my) * l2
    sxy = (sums[:, _SXY] - mx * sums[:, _SY] - my * sums[:, _SX] + n * mx * my) * l2
    wxx = (sums[:, _MXX] - mass * mx * mx) * l2
    wyy = (sums[:, _MYY] - mass * my * my) * l2
    wxy = (sums[:, _MXY] - mass * mx * my) * l2
    sx = (sums[:, _SX] - n * mx) * model.module_size  # first moments: the lambda3 term
    sy = (sums[:, _SY] - n * my) * model.module_size
    return terms_from_moments(sxx, syy, sxy, wxx, wyy, wxy, model, collinear, sx, sy).fitness


def _margins_from_sums(sums: np.ndarray, x: np.ndarray, y: np.ndarray, model: FitnessModel) -> np.ndarray:
    """Hover margins (P,) N of candidates with raw sums (P, 10) and cell coordinates x, y (P, n).

    f = a + b x + c y with G [a, b, c] = M g [1, mx, my], G the unit-weight Gram matrix of
    [1, x, y]: sum f = M g and zero torque about the mass centre (mx, my), the minimum-norm
    allocation of ``fitness.hover_thrusts_cells`` written in raw cell coordinates.
    """
    mass = model.total_mass
    n = float(model.n)
    gram = np.empty((sums.shape[0], 3, 3))
    gram[:, 0, 0] = n
    gram[:, 0, 1] = gram[:, 1, 0] = sums[:, _SX]
    gram[:, 0, 2] = gram[:, 2, 0] = sums[:, _SY]
    gram[:, 1, 1] = sums[:, _SXX]
    gram[:, 1, 2] = gram[:, 2, 1] = sums[:, _SXY]
    gram[:, 2, 2] = sums[:, _SYY]
    rhs = mass * GRAVITY * np.stack([np.ones(sums.shape[0]), sums[:, _MX] / mass, sums[:, _MY] / mass], axis=1)
    margin = np.full(sums.shape[0], -np.inf)
    ok = np.abs(np.linalg.det(gram)) > 1e-9
    if np.any(ok):
        coef = np.linalg.solve(gram[ok], rhs[ok][..., None])[..., 0]
        thrust = np.abs(coef[:, :1] + coef[:, 1:2] * x[ok] + coef[:, 2:3] * y[ok])
        margin[ok] = np.min(model.max_thrusts - thrust, axis=1)
    # Collinear candidates (singular G) keep -inf: they are under-actuated anyway.
    return margin


class _Layout:
    """Mutable search state: cells of each module, occupancy index and raw sums."""

    def __init__(self, cells: IntArray, model: FitnessModel) -> None:
        self.model = model
        self.set(cells)

    def set(self, cells: IntArray) -> None:
        self.cells = np.array(cells, dtype=np.int64)
        self.sums = _raw_sums(self.cells, self.model.masses)
        # Occupancy grid with a 2-cell margin: grid[c - origin] is True where a module sits.
        self.origin = self.cells.min(axis=0) - 2
        local = self.cells - self.origin
        self.grid = np.zeros(tuple(local.max(axis=0) + 3), dtype=bool)
        self.grid[local[:, 0], local[:, 1]] = True

    def movable(self) -> np.ndarray:
        """Modules whose removal keeps the layout edge-connected (0-based indices, sorted).

        A module whose occupied edge neighbours are joined through its 8-neighbourhood ring is
        removable (a local test, vectorised); only the others get an exact graph check."""
        g = self.grid
        local = self.cells - self.origin
        ring = np.stack([g[local[:, 0] + dx, local[:, 1] + dy] for dx, dy in _RING], axis=1)  # (n, 8)
        code = ring.astype(np.int64) @ (1 << np.arange(8))
        candidates = _LOCALLY_REMOVABLE[code]
        for i in np.flatnonzero(~candidates):
            g[local[i, 0], local[i, 1]] = False
            candidates[i] = ndimage.label(g)[1] == 1  # default structure: edge connectivity
            g[local[i, 0], local[i, 1]] = True
        return np.flatnonzero(candidates)

    # -- neighbourhoods -----------------------------------------------------------------------

    def swaps(self, pair_i: np.ndarray, pair_j: np.ndarray):
        """Raw sums (P, 10) after swapping the modules of each pair (i, j)."""
        x = self.cells[:, 0].astype(np.float64)
        y = self.cells[:, 1].astype(np.float64)
        dm = self.model.masses[pair_i] - self.model.masses[pair_j]
        xi, yi, xj, yj = x[pair_i], y[pair_i], x[pair_j], y[pair_j]
        sums = np.repeat(self.sums[None], pair_i.shape[0], axis=0)
        # Module i moves to j's cell and vice versa: unit sums unchanged, mass sums shift by dm.
        sums[:, _MX] += dm * (xj - xi)
        sums[:, _MY] += dm * (yj - yi)
        sums[:, _MXX] += dm * (xj * xj - xi * xi)
        sums[:, _MYY] += dm * (yj * yj - yi * yi)
        sums[:, _MXY] += dm * (xj * yj - xi * yi)
        return sums

    def moves(self):
        """Every connectivity-preserving move of one module to a free perimeter cell.

        Returns (module (P,), target cells (P, 2), raw sums (P, 10), collinear (P,) bool).
        """
        cells = self.cells
        n = cells.shape[0]
        movable = self.movable()
        # Free cells touching the layout, with how many modules they touch.
        g = self.grid
        count_grid = np.zeros(g.shape, dtype=np.int64)
        count_grid[1:-1, 1:-1] = g[2:, 1:-1].astype(np.int64) + g[:-2, 1:-1] + g[1:-1, 2:] + g[1:-1, :-2]
        count_grid[g] = 0
        fx, fy = np.nonzero(count_grid)
        count = count_grid[fx, fy]
        free = np.stack([fx, fy], axis=1) + self.origin
        src = cells[movable]  # (a, 2)
        adjacent = np.abs(src[:, None, :] - free[None, :, :]).sum(axis=2) == 1  # (a, f)
        valid = count[None, :] - adjacent >= 1  # the target must touch a module that stays
        mi, fi = np.nonzero(valid)
        module = movable[mi]
        target = free[fi]
        x0 = cells[module, 0].astype(np.float64)
        y0 = cells[module, 1].astype(np.float64)
        x1 = target[:, 0].astype(np.float64)
        y1 = target[:, 1].astype(np.float64)
        m = self.model.masses[module]
        delta = np.stack([x1 - x0, y1 - y0, x1 * x1 - x0 * x0, y1 * y1 - y0 * y0, x1 * y1 - x0 * y0], axis=1)
        sums = self.sums[None] + np.concatenate([delta, delta * m[:, None]], axis=1)
        # Collinear after the move iff the other n-1 modules share the target's row or column.
        low = cells.min(axis=0) - 1  # targets lie within one cell of the bounding box
        col_x = np.bincount(cells[:, 0] - low[0], minlength=n + 3)[target[:, 0] - low[0]] - (x0 == x1)
        col_y = np.bincount(cells[:, 1] - low[1], minlength=n + 3)[target[:, 1] - low[1]] - (y0 == y1)
        collinear = (col_x == n - 1) | (col_y == n - 1)
        return module, target, sums, collinear

    def coords_after_swaps(self, pair_i, pair_j):
        x = np.repeat(self.cells[None, :, 0].astype(np.float64), pair_i.shape[0], axis=0)
        y = np.repeat(self.cells[None, :, 1].astype(np.float64), pair_i.shape[0], axis=0)
        rows = np.arange(pair_i.shape[0])
        x[rows, pair_i], x[rows, pair_j] = x[rows, pair_j], x[rows, pair_i].copy()
        y[rows, pair_i], y[rows, pair_j] = y[rows, pair_j], y[rows, pair_i].copy()
        return x, y

    def coords_after_moves(self, module, target):
        x = np.repeat(self.cells[None, :, 0].astype(np.float64), module.shape[0], axis=0)
        y = np.repeat(self.cells[None, :, 1].astype(np.float64), module.shape[0], axis=0)
        rows = np.arange(module.shape[0])
        x[rows, module] = target[:, 0]
        y[rows, module] = target[:, 1]
        return x, y


# ---------------------------------------------------------------------------------------------
# The search.

# Relative improvement below which a step is treated as float noise (prevents cycling).
_REL_EPS = 1e-12
# Centres (cells) of the compact start layouts tried; the best is kept.
_START_CENTRES = ((0.0, 0.0), (0.5, 0.0), (0.5, 0.5), (0.25, 0.5))
_KICK_SWAP_P = 0.5


class _Search:
    """Steepest ascent and kicks on one :class:`_Layout` (internal to :func:`run_default`)."""

    def __init__(self, model: FitnessModel, settings: DefaultSettings, rng: np.random.Generator) -> None:
        self.model = model
        self.constrained = bool(settings.hover_constraint)
        self.rng = rng
        masses = model.masses
        i, j = np.triu_indices(model.n, k=1)
        keep = masses[i] != masses[j]  # swapping equal masses changes nothing
        self.pair_i, self.pair_j = i[keep], j[keep]
        self.evaluations = 0

    def score(self, cells: IntArray) -> tuple[float, float]:
        """(fitness, hover margin N) of one layout by the reference vectorised functions."""
        fit = float(evaluate_cells(cells[None], self.model).fitness[0])
        margin = float(hover_margins_cells(cells[None], self.model)[0]) if self.constrained else 0.0
        return fit, margin

    def better(self, fit: float, margin: float, ref_fit: float, ref_margin: float) -> bool:
        """Lexicographic order: feasible beats infeasible; then fitness (or margin if infeasible)."""
        if self.constrained:
            feasible, ref_feasible = margin >= 0.0, ref_margin >= 0.0
            if feasible != ref_feasible:
                return feasible
            if not feasible:
                return margin > ref_margin + _REL_EPS * max(1.0, abs(ref_margin))
        return fit > ref_fit + _REL_EPS * max(1.0, abs(ref_fit))

    def step(self, layout: _Layout, fit: float, margin: float) -> Optional[IntArray]:
        """One steepest-ascent step: the best improving neighbour's cells, or None at a local optimum."""
        cells = layout.cells
        collinear_now = bool(np.ptp(cells[:, 0]) == 0 or np.ptp(cells[:, 1]) == 0)
        swap_sums = layout.swaps(self.pair_i, self.pair_j)
        module, target, move_sums, move_collinear = layout.moves()
        n_swap = swap_sums.shape[0]
        sums = np.concatenate([swap_sums, move_sums])
        collinear = np.concatenate([np.full(n_swap, collinear_now), move_collinear])
        cand_fit = _fitness_from_sums(sums, self.model, collinear)
        self.evaluations += sums.shape[0]
        feasible_now = margin >= 0.0 or not self.constrained
        threshold = fit + _REL_EPS * max(1.0, abs(fit)) if np.isfinite(fit) else -np.inf
        if feasible_now:
            pick = np.flatnonzero(cand_fit > threshold) if np.isfinite(threshold) else np.flatnonzero(np.isfinite(cand_fit))
            if pick.size == 0:
                return None
            pick = pick[np.argsort(-cand_fit[pick], kind="stable")]
            if self.constrained:
                margins = self._margins(layout, pick, n_swap, sums, module, target)
                ok = np.flatnonzero(margins >= 0.0)
                if ok.size == 0:
                    return None
                pick = pick[ok]
            return self._cells_of(layout, int(pick[0]), n_swap, module, target)
        # Infeasible under the constraint: the best feasible neighbour, else the largest margin.
        everyone = np.arange(sums.shape[0])
        margins = self._margins(layout, everyone, n_swap, sums, module, target)
        feasible = np.flatnonzero(margins >= 0.0)
        if feasible.size:
            best = int(feasible[np.argmax(cand_fit[feasible])])
        else:
            best = int(np.argmax(margins))
            if not margins[best] > margin + _REL_EPS * max(1.0, abs(margin)):
                return None
        return self._cells_of(layout, best, n_swap, module, target)

    def _margins(self, layout, pick, n_swap, sums, module, target) -> np.ndarray:
        is_swap = pick < n_swap
        out = np.empty(pick.shape[0])
        if np.any(is_swap):
            k = pick[is_swap]
            x, y = layout.coords_after_swaps(self.pair_i[k], self.pair_j[k])
            out[is_swap] = _margins_from_sums(sums[k], x, y, self.model)
        if np.any(~is_swap):
            k = pick[~is_swap]
            x, y = layout.coords_after_moves(module[k - n_swap], target[k - n_swap])
            out[~is_swap] = _margins_from_sums(sums[k], x, y, self.model)
        return out

    def _cells_of(self, layout, k, n_swap, module, target) -> IntArray:
        cells = layout.cells.copy()
        if k < n_swap:
            i, j = self.pair_i[k], self.pair_j[k]
            cells[[i, j]] = cells[[j, i]]
        else:
            cells[module[k - n_swap]] = target[k - n_swap]
        return cells

    def kick(self, layout: _Layout, size: int) -> IntArray:
        """``size`` random swaps / connectivity-preserving moves (each kind with probability 1/2)."""
        for _ in range(size):
            cells = layout.cells.copy()
            if self.pair_i.size and self.rng.random() < _KICK_SWAP_P:
                k = int(self.rng.integers(self.pair_i.size))
                i, j = self.pair_i[k], self.pair_j[k]
                cells[[i, j]] = cells[[j, i]]
            else:
                module, target, _, _ = layout.moves()
                if module.size == 0:
                    continue
                k = int(self.rng.integers(module.size))
                cells[module[k]] = target[k]
            layout.set(cells)
        return layout.cells


def run_default(
    model: FitnessModel,
    settings: DefaultSettings,
    rng: np.random.Generator,
    budget: Budget = Budget(),
    progress: ProgressCallback | None = None,
) -> OptimizerResult:
    """Optimize a flight structure by iterated steepest-ascent local search (module docstring).

    Parameters
    ----------
    model : FitnessModel
        Modules and fitness weights.
    settings : DefaultSettings
    rng : numpy Generator
        Drives the kicks only; the same seed gives the same result.
    budget : Budget
        Checked once per improvement round.
    progress : callable or None
        Called with a :class:`Progress` after every round.

    Returns
    -------
    OptimizerResult
        ``generations`` counts improvement rounds (one neighbourhood scan each);
        ``best_fitness_history[0]`` is the start layout's fitness, then one entry per round
        (-inf while no hover-feasible layout is known under the constraint).

    Raises
    ------
    InfeasibleHoverError
        With ``hover_constraint`` on, when no layout found can hover within the modules' max thrust.
    """
    if not isinstance(settings, DefaultSettings):
        raise SettingsError(f"run_default needs DefaultSettings, got {type(settings).__name__}")
    search = _Search(model, settings, rng)
    starts = [compact_layout(model.masses, c) for c in _START_CENTRES]
    scored = [search.score(c) for c in starts]
    best_k = 0
    for k in range(1, len(starts)):
        if search.better(*scored[k], *scored[best_k]):
            best_k = k
    best_cells = starts[best_k]
    best_fit, best_margin = scored[best_k]
    search.evaluations += len(starts)

    def reported(fit: float, margin: float) -> float:
        return fit if (margin >= 0.0 or not search.constrained) else -np.inf

    history = [reported(best_fit, best_margin)]
    cells_history = [best_cells.copy()]
    target = settings.target_fitness
    layout = _Layout(best_cells, model)
    cur_fit, cur_margin = best_fit, best_margin
    rounds = 0
    stall = 0
    stopped_by = "converged"

    def reached() -> bool:
        return target is not None and reported(best_fit, best_margin) >= target

    while True:
        if reached():
            stopped_by = "target"
            break
        reason = budget.exhausted()
        if reason is not None:
            stopped_by = reason
            break
        if rounds >= settings.max_rounds:
            stopped_by = "max_generations"
            break
        rounds += 1
        nxt = search.step(layout, cur_fit, cur_margin)
        if nxt is not None:
            layout.set(nxt)
            cur_fit, cur_margin = search.score(nxt)
            if search.better(cur_fit, cur_margin, best_fit, best_margin):
                best_cells, best_fit, best_margin = nxt.copy(), cur_fit, cur_margin
                stall = 0
        else:
            # Local optimum: keep it if at least as good as the incumbent, then restart or kick.
            if not search.better(best_fit, best_margin, cur_fit, cur_margin):
                best_cells, best_fit, best_margin = layout.cells.copy(), cur_fit, cur_margin
            if stall >= settings.max_stall_descents:
                stopped_by = "converged"
                history.append(reported(best_fit, best_margin))
                cells_history.append(best_cells.copy())
                break
            stall += 1
            if rng.random() < settings.restart_probability:
                layout.set(random_compact_layout(model.masses, rng))
            else:
                layout.set(best_cells)
                search.kick(layout, settings.kick_size)
            cur_fit, cur_margin = search.score(layout.cells)
        history.append(reported(best_fit, best_margin))
        cells_history.append(best_cells.copy())
        if progress is not None:
            progress(Progress(rounds, history[-1], search.evaluations, budget.elapsed()))

    if search.constrained and best_margin < 0.0:
        raise InfeasibleHoverError(
            f"no layout found whose minimum-norm hover thrusts stay within the modules' max thrust "
            f"(best margin {best_margin:.3g} N); add thrust, remove heavy modules, or set "
            f"hover_constraint=False",
            best_cells,
            best_margin,
        )
    return OptimizerResult(
        cells=best_cells,
        fitness=best_fit,
        evaluations=search.evaluations,
        generations=rounds,
        best_fitness_history=tuple(history),
        best_cells_history=tuple(cells_history),
        stopped_by=stopped_by,
    )
