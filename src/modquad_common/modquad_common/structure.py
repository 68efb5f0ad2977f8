"""Structure model: AIM <-> grid cells <-> positions, validity, mass properties.

Conventions (``DESIGN.md``):

* Faces f1..f4 of a module step (+x, +y, -x, -y) by the module size ``l`` (the paper's Step
  matrix). Face ``p`` (0-based here) is opposite face ``(p + 2) % 4``; a quarter turn
  counter-clockwise maps face ``p`` to ``(p + 1) % 4``.
* AIM (assembly incidence matrix): int array (n, 4); ``aim[i, p] = j`` (1-based module number)
  means face p of module i+1 docks to module j; ``0`` is a free face. The same 1-based form is
  used in messages and files.
* Cells: int array (n, 2), the grid cell of each module in units of ``l``; module 1 of an AIM
  decoded by :func:`aim_to_cells` sits at (0, 0).
* Positions d_i: float array (n, 3), m, in the structure frame (origin at the mass centre, z = 0).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
import math

import numpy as np
import numpy.typing as npt

from .errors import (
    AsymmetricLinkError,
    DisconnectedStructureError,
    ModquadError,
    OverlapError,
    StructureError,
)
from .geometry import skew
from .inventory import Module

#: Step of faces f1..f4 in grid cells (the paper's Step matrix without its zero z row).
FACE_STEPS = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], dtype=np.int64)
#: Index of the face opposite to each face.
OPPOSITE_FACE = np.array([2, 3, 0, 1], dtype=np.int64)

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


def _as_aim(aim: npt.ArrayLike) -> IntArray:
    array = np.asarray(aim)
    if array.ndim == 1 and array.size % 4 == 0:
        array = array.reshape(-1, 4)
    if array.ndim != 2 or array.shape[1] != 4:
        raise StructureError(f"an AIM must be n x 4 (or n*4 row-major), got shape {np.shape(aim)}")
    if array.size and not np.issubdtype(array.dtype, np.integer):
        if not np.all(np.isfinite(array)) or np.any(array != np.round(array)):
            raise StructureError("AIM entries must be integers")
    array = array.astype(np.int64)
    n = array.shape[0]
    if n == 0:
        raise StructureError("an AIM needs at least one module")
    if array.min() < 0 or array.max() > n:
        raise StructureError(f"AIM entries must be 0 (free) or a module number 1..{n}")
    return array


def aim_to_tree(aim: npt.ArrayLike) -> tuple[IntArray, IntArray]:
    """Decode an AIM (PosTreeSearch): depth-first from module 1 with the Step matrix.

    Checks that every link is mirrored on the opposite face, that the links form one tree
    spanning all modules, and that no two modules share a cell.

    Returns
    -------
    cells : int array (n, 2)
        Grid cell of each module, module 1 at (0, 0).
    parent : int array (n,)
        0-based index of each module's parent in the tree rooted at module 1; ``parent[0] = -1``.
    """
    aim = _as_aim(aim)
    n = aim.shape[0]
    for i in range(n):
        for p in range(4):
            j = aim[i, p] - 1
            if j < 0:
                continue
            if j == i:
                raise AsymmetricLinkError(f"face f{p + 1} of module {i + 1} docks to itself")
            q = OPPOSITE_FACE[p]
            if aim[j, q] != i + 1:
                raise AsymmetricLinkError(
                    f"face f{p + 1} of module {i + 1} docks module {j + 1}, but face f{q + 1} of "
                    f"module {j + 1} holds {aim[j, q] or 'nothing'} (links must be mirrored on "
                    "opposite faces)"
                )
    links = int(np.count_nonzero(aim)) // 2
    if links != n - 1:
        raise DisconnectedStructureError(
            f"{n} modules need exactly {n - 1} links to form one tree, the AIM has {links}"
        )
    cells = np.zeros((n, 2), dtype=np.int64)
    parent = np.full(n, -1, dtype=np.int64)
    visited = np.zeros(n, dtype=bool)
    visited[0] = True
    stack = [0]
    while stack:
        i = stack.pop()
        for p in range(3, -1, -1):  # pushed in reverse so f1 is explored first
            j = aim[i, p] - 1
            if j < 0 or j == parent[i]:
                continue
            if visited[j]:
                raise DisconnectedStructureError(f"the links of module {j + 1} close a cycle")
            visited[j] = True
            parent[j] = i
            cells[j] = cells[i] + FACE_STEPS[p]
            stack.append(j)
    if not visited.all():
        missing = ", ".join(str(k + 1) for k in np.flatnonzero(~visited)[:5])
        raise DisconnectedStructureError(f"module(s) {missing} are not connected to module 1")
    check_no_overlap(cells)
    return cells, parent


def aim_to_cells(aim: npt.ArrayLike) -> IntArray:
    """Grid cells (n, 2) of a valid AIM (module 1 at the origin); see :func:`aim_to_tree`."""
    return aim_to_tree(aim)[0]


def check_no_overlap(cells: npt.ArrayLike) -> None:
    """Raise :class:`OverlapError` when two modules share a cell."""
    cells = np.asarray(cells, dtype=np.int64)
    keys: dict[tuple[int, ...], int] = {}
    for index, cell in enumerate(map(tuple, cells)):
        if cell in keys:
            raise OverlapError(f"modules {keys[cell] + 1} and {index + 1} both occupy cell {cell}")
        keys[cell] = index


def tree_to_aim(cells: npt.ArrayLike, parent: npt.ArrayLike) -> IntArray:
    """The AIM (1-based, 0 = free) of the tree given by cells and a parent array (root: -1)."""
    cells = np.asarray(cells, dtype=np.int64)
    parent = np.asarray(parent, dtype=np.int64)
    n = cells.shape[0]
    aim = np.zeros((n, 4), dtype=np.int64)
    for child in range(n):
        par = parent[child]
        if par < 0:
            continue
        step = cells[child] - cells[par]
        matches = np.flatnonzero(np.all(FACE_STEPS == step, axis=1))
        if matches.size != 1:
            raise StructureError(
                f"modules {par + 1} and {child + 1} are linked but not neighbours"
            )
        p = int(matches[0])
        aim[par, p] = child + 1
        aim[child, OPPOSITE_FACE[p]] = par + 1
    return aim


def canonical_tree(cells: npt.ArrayLike) -> IntArray:
    """Parent array of the canonical spanning tree of a layout: breadth-first from module 1,
    faces tried in the order f1..f4. Raises if cells overlap or are not edge-connected.
    """
    cells = np.asarray(cells, dtype=np.int64)
    if cells.ndim != 2 or cells.shape[1] != 2 or cells.shape[0] == 0:
        raise StructureError(f"cells must be an (n, 2) integer array, got shape {cells.shape}")
    check_no_overlap(cells)
    where = {tuple(c): i for i, c in enumerate(cells)}
    n = cells.shape[0]
    parent = np.full(n, -1, dtype=np.int64)
    seen = np.zeros(n, dtype=bool)
    seen[0] = True
    queue = deque([0])
    while queue:
        i = queue.popleft()
        for p in range(4):
            j = where.get(tuple(cells[i] + FACE_STEPS[p]))
            if j is not None and not seen[j]:
                seen[j] = True
                parent[j] = i
                queue.append(j)
    if not seen.all():
        missing = ", ".join(str(k + 1) for k in np.flatnonzero(~seen)[:5])
        raise DisconnectedStructureError(
            f"module(s) {missing} do not touch the rest of the layout"
        )
    return parent


def canonical_aim(cells: npt.ArrayLike) -> IntArray:
    """The canonical AIM of a layout (DESIGN.md): the breadth-first tree from module 1."""
    return tree_to_aim(cells, canonical_tree(cells))


def normalize_cells(cells: npt.ArrayLike) -> IntArray:
    """Translate a layout so module 1 sits at cell (0, 0) (the frame of :func:`aim_to_cells`)."""
    cells = np.asarray(cells, dtype=np.int64)
    return cells - cells[..., :1, :]


def is_collinear(cells: npt.ArrayLike) -> npt.NDArray[np.bool_] | bool:
    """True where all modules lie on one straight line (exact integer test; under-actuated).

    ``cells`` is (n, 2) or a population (P, n, 2) of integer grid cells, not necessarily
    connected (the actuated subset of a layout with passive modules is not). The layout is
    collinear iff every cross product (p_i - p_0) x (p_k - p_0) is 0, with p_k the first cell
    that differs from p_0; this includes fewer than three modules and diagonal lines.
    """
    cells = np.asarray(cells, dtype=np.int64)
    if cells.shape[-2] == 0:
        result = np.ones(cells.shape[:-2], dtype=bool)
        return bool(result) if result.ndim == 0 else result
    offsets = cells - cells[..., :1, :]
    first = np.argmax(np.any(offsets != 0, axis=-1), axis=-1)  # 0 when all cells coincide
    direction = np.take_along_axis(offsets, first[..., None, None], axis=-2)  # (..., 1, 2)
    cross = offsets[..., 0] * direction[..., 1] - offsets[..., 1] * direction[..., 0]
    result = np.all(cross == 0, axis=-1)
    return bool(result) if result.ndim == 0 else result


def positions_from_cells(
    cells: npt.ArrayLike, masses: npt.ArrayLike, module_size: float
) -> FloatArray:
    """Module positions d_i (m, structure frame): ``l * cells`` shifted so the mass-weighted
    centre is the origin. ``cells`` (n, 2) or (P, n, 2); returns (..., n, 3) with z = 0.
    """
    cells = np.asarray(cells, dtype=np.float64)
    masses = np.asarray(masses, dtype=np.float64)
    xy = module_size * cells
    centre = np.einsum("...ni,n->...i", xy, masses) / masses.sum()
    xy = xy - centre[..., None, :]
    return np.concatenate([xy, np.zeros(xy.shape[:-1] + (1,))], axis=-1)


def total_inertia(
    positions: npt.ArrayLike, masses: npt.ArrayLike, inertias: npt.ArrayLike
) -> FloatArray:
    """Total inertia J_S about the mass centre (paper eq. Js), kg m^2, (3, 3) or (P, 3, 3).

    ``positions`` (..., n, 3) in m relative to the mass centre, ``masses`` (n,) kg, ``inertias``
    (n, 3) principal moments kg m^2. The general parallel-axis form m (|d|^2 I - d d^T) reduces to
    the paper's matrix for z = 0.
    """
    d = np.asarray(positions, dtype=np.float64)
    masses = np.asarray(masses, dtype=np.float64)
    own = np.diag(np.asarray(inertias, dtype=np.float64).sum(axis=0))
    second = np.einsum("n,...ni,...nj->...ij", masses, d, d)
    trace = np.trace(second, axis1=-2, axis2=-1)[..., None, None]
    return own + trace * np.eye(3) - second


def allocation_matrix(positions: npt.ArrayLike) -> FloatArray:
    """W = [I3 ... I3; [d_1]x ... [d_n]x], (6, 3n): maps stacked module forces F (structure
    frame, N) to the body wrench [force (N); torque about the mass centre (N m)].
    """
    d = np.asarray(positions, dtype=np.float64)
    n = d.shape[0]
    top = np.tile(np.eye(3), (1, n))
    bottom = np.concatenate(list(skew(d)), axis=1)
    return np.vstack([top, bottom])


def check_mass_properties(
    mass: float, inertia: npt.ArrayLike, error: type[ModquadError] = StructureError
) -> None:
    """Raise ``error`` unless ``mass`` (kg) is finite and > 0 and ``inertia`` (3, 3) kg m^2 is a
    finite, symmetric, positive definite matrix: what a rigid body's dynamics (and a controller
    that inverts them) need.
    """
    matrix = np.asarray(inertia, dtype=np.float64)
    if not (math.isfinite(mass) and mass > 0):
        raise error(f"mass must be finite and > 0 kg, got {mass}")
    if (
        matrix.shape != (3, 3)
        or not np.all(np.isfinite(matrix))
        or not np.allclose(matrix, matrix.T)
    ):
        raise error("inertia must be a finite symmetric 3 x 3 matrix")
    if np.linalg.eigvalsh(matrix).min() <= 0:
        raise error("inertia must be positive definite")


@dataclass(frozen=True, eq=False)
class FlightStructure:
    """A docked layout of modules.

    Attributes
    ----------
    modules : tuple[Module, ...]
        The modules in structure order (row i of the AIM is ``modules[i]``).
    cells : int array (n, 2)
        Grid cell of each module (normalised so module 1 is at (0, 0)).
    module_size : float
        Side l of a module's docking frame, m.
    """

    modules: tuple[Module, ...]
    cells: IntArray
    module_size: float
    masses: FloatArray = field(init=False, repr=False)
    inertias: FloatArray = field(init=False, repr=False)
    max_thrusts: FloatArray = field(init=False, repr=False)
    positions: FloatArray = field(init=False, repr=False)
    inertia: FloatArray = field(init=False, repr=False)
    aim: IntArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.module_size) and self.module_size > 0):
            raise StructureError(
                f"module_size must be a finite length > 0 m, got {self.module_size}"
            )
        cells = np.asarray(self.cells)
        if cells.shape != (len(self.modules), 2):
            raise StructureError(
                f"{len(self.modules)} modules need (n, 2) cells, got shape {cells.shape}"
            )
        cells = normalize_cells(cells)
        aim = canonical_aim(cells)
        masses = np.array([m.mass for m in self.modules], dtype=np.float64)
        inertias = np.array([m.inertia for m in self.modules], dtype=np.float64)
        positions = positions_from_cells(cells, masses, self.module_size)
        values = {
            "cells": cells,
            "masses": masses,
            "inertias": inertias,
            "max_thrusts": np.array([m.max_thrust for m in self.modules], dtype=np.float64),
            "positions": positions,
            "inertia": total_inertia(positions, masses, inertias),
            "aim": aim,
        }
        for name, value in values.items():
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def from_aim(
        cls, modules: Sequence[Module], aim: npt.ArrayLike, module_size: float
    ) -> FlightStructure:
        """Decode an AIM (any spanning tree of the layout) into a structure."""
        aim = _as_aim(aim)
        if aim.shape[0] != len(modules):
            raise StructureError(f"the AIM has {aim.shape[0]} rows for {len(modules)} modules")
        return cls(tuple(modules), aim_to_cells(aim), module_size)

    @property
    def n(self) -> int:
        """Number of modules."""
        return len(self.modules)

    @property
    def total_mass(self) -> float:
        """M, kg."""
        return float(self.masses.sum())

    @property
    def over_actuated(self) -> bool:
        """True unless all actuated modules (max_thrust > 0) are collinear."""
        actuated = self.max_thrusts > 0.0
        return int(actuated.sum()) >= 3 and not is_collinear(self.cells[actuated])


def random_layout(n: int, rng: np.random.Generator) -> IntArray:
    """A random connected layout of n modules (cells (n, 2)): each module is placed on a random
    free cell beside the modules placed before it (random polyomino growth). For tests and
    benchmarks; not uniform over polyominoes.
    """
    cells = [(0, 0)]
    occupied = {(0, 0)}
    while len(cells) < n:
        base = cells[rng.integers(len(cells))]
        step = FACE_STEPS[rng.integers(4)]
        cell = (base[0] + int(step[0]), base[1] + int(step[1]))
        if cell not in occupied:
            occupied.add(cell)
            cells.append(cell)
    return np.array(cells, dtype=np.int64)


def aims_to_cells(aims: npt.ArrayLike) -> IntArray:
    """Batched PosTreeSearch: cells (P, n, 2) of a population of valid AIM trees (P, n, 4).

    Breadth-first level by level over the whole population at once (each module is visited
    once), so the cost is O(P n) numpy work plus O(depth) calls. The AIMs are assumed valid trees
    (as the GA produces); validate single AIMs from outside with :func:`aim_to_tree`.
    """
    aims = np.asarray(aims, dtype=np.int64)
    count, n, _ = aims.shape
    # Flat (P*n) indexing with one integer per module and cells packed into one integer
    # (x * base + y, |x|, |y| < n): 1-D takes are far cheaper than row-wise fancy indexing.
    base = 2 * n + 1
    links = aims.reshape(count * n, 4) - 1  # -1 = free
    packed_steps = FACE_STEPS[:, 0] * base + FACE_STEPS[:, 1]
    packed = np.zeros(count * n, dtype=np.int64)
    node = np.arange(count, dtype=np.int64) * n  # the roots
    came_from = np.full(count, -1, dtype=np.int64)
    while node.size:
        offset = node - node % n
        neighbours = np.take(links, node, axis=0)  # (F, 4)
        neighbours[neighbours == (came_from - offset)[:, None]] = -1
        f_index, face = np.nonzero(neighbours >= 0)
        child = np.take(offset, f_index) + neighbours[f_index, face]
        parent = np.take(node, f_index)
        packed[child] = np.take(packed, parent) + np.take(packed_steps, face)
        node, came_from = child, parent
    x = np.floor_divide(packed + n * base + n, base) - n
    y = packed - x * base
    return np.stack([x, y], axis=-1).reshape(count, n, 2)
