"""Tree operators of the GA (paper Sec. IV-B): serial-chain initialisation and Crossover (Alg. 3).

A chromosome is an AIM tree rooted at module 1. Populations are stored as

* ``cells``  int array (P, n, 2): grid cell of every module, module 1 at (0, 0);
* ``parent`` int array (P, n): 0-based parent of every module, ``parent[:, 0] = -1``;

which is a bijection with the AIM (:func:`~modquad_opt.structure.tree_to_aim` /
:func:`~modquad_opt.structure.aim_to_tree`). Every operator here works on a whole batch at once
with numpy; :func:`crossover_reference` is the literal per-chromosome Alg. 3 on an AIM, kept as
the test oracle of :func:`crossover_batch`.

Crossover of one chromosome (Alg. 3), repeated until feasible:

1. pick a cut module ``r`` uniformly among modules 2..n (the root has no link to cut); the right
   tree is ``r`` and its descendants, the left tree the rest (it holds module 1);
2. delete the link ``r``-``parent(r)``; LF / RF are the AIM-free faces (no tree link on them,
   whether or not a non-tree neighbour touches them) of left / right modules;
3. pick L uniformly in LF and R uniformly in RF (each a (module, face) pair);
4. rotate the right tree by k quarter turns (faces q -> (q + k) % 4, cells about R's module) so
   face R ends up opposite face L, place R's module on the cell beside face L and re-root the
   right tree at R's module with parent L's module;
5. infeasible (two modules share a cell): retry the whole attempt (new r, L, R).

The batched form retries only the failed chromosomes, so each child has exactly the distribution
of the per-child loop.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .errors import StructureError
from .structure import FACE_STEPS, OPPOSITE_FACE, aim_to_tree

IntArray = npt.NDArray[np.int64]

# Face index of a unit step (dx, dy), looked up at (dx + 1) * 3 + (dy + 1); -1 for non-steps.
_STEP_TO_FACE = np.full(9, -1, dtype=np.int64)
for _p, (_dx, _dy) in enumerate(FACE_STEPS):
    _STEP_TO_FACE[(_dx + 1) * 3 + (_dy + 1)] = _p
# cos / sin of k quarter turns counter-clockwise (face p -> p + 1).
_COS = np.array([1, 0, -1, 0], dtype=np.int64)
_SIN = np.array([0, 1, 0, -1], dtype=np.int64)
# Set bits of a 4-bit face mask: their count, and the index of the j-th set bit.
_POPCOUNT = np.array([bin(m).count("1") for m in range(16)], dtype=np.int32)
_NTH_BIT = np.array(
    [[[p for p in range(4) if m >> p & 1][j] if j < bin(m).count("1") else -1 for j in range(4)] for m in range(16)],
    dtype=np.int64,
)

#: Rounds of batched rejection before giving up; an attempt that reproduces the parent is always
#: feasible, so reaching this means a bug, not bad luck.
MAX_ROUNDS = 10_000


def chain_population(n: int, size: int, rng: np.random.Generator) -> tuple[IntArray, IntArray]:
    """Random serial chains (paper: "each chromosome randomly initialized as a serial chain").

    Each chromosome is a random permutation of the modules along the x axis; its tree is the
    path, rooted at module 1 (cell (0, 0)).

    Returns
    -------
    cells : int array (size, n, 2)
    parent : int array (size, n)
    """
    if n < 1 or size < 0:
        raise StructureError(f"need n >= 1 modules and size >= 0 chains, got n={n}, size={size}")
    order = rng.permuted(np.tile(np.arange(n), (size, 1)), axis=1)  # order[b, k]: module at x = k
    slot = np.argsort(order, axis=1)  # slot[b, i]: x position of module i
    x = slot - slot[:, :1]
    cells = np.zeros((size, n, 2), dtype=np.int64)
    cells[..., 0] = x
    # Parent: the neighbour on the line one step closer to module 1.
    toward = np.where(x > 0, slot - 1, slot + 1)
    rows = np.arange(size)[:, None]
    parent = order[rows, np.clip(toward, 0, n - 1)]
    parent[:, 0] = -1
    return cells, parent.astype(np.int64)


def link_faces(cells: IntArray, parent: IntArray) -> IntArray:
    """Face of ``parent[i]`` that docks module i, (P, n); -1 for the root."""
    rows = np.arange(cells.shape[0])[:, None]
    step = cells - cells[rows, np.maximum(parent, 0)]
    face = _STEP_TO_FACE[(step[..., 0] + 1) * 3 + (step[..., 1] + 1)]
    return np.where(parent < 0, -1, face)


def subtree_mask(parent: IntArray, r: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    """(P, n) bool: module i is ``r[b]`` or a descendant of it in tree b."""
    parent = np.asarray(parent, dtype=np.int64)
    size = parent.shape[0]
    return _descendants(parent)[np.arange(size), np.asarray(r)]


def _descendants(parent: IntArray) -> npt.NDArray[np.bool_]:
    """(P, n, n) bool: ``desc[b, r, i]`` is True when module i is r or below r in tree b.

    Built by walking every module up to the root at once (at most n - 1 steps)."""
    size, n = parent.shape
    desc = np.zeros((size, n, n), dtype=bool)
    flat = desc.reshape(-1)
    # Flat index of desc[b, cur, i] is (b * n + cur) * n + i.
    rows = (np.arange(size) * n)[:, None]
    cols = np.arange(n)[None, :]
    cur = np.broadcast_to(cols, (size, n)).copy()
    alive = np.ones((size, n), dtype=bool)
    while alive.any():
        flat[((rows + cur) * n + cols)[alive]] = True
        cur = np.where(alive, parent[np.arange(size)[:, None], np.maximum(cur, 0)], -1)
        alive = cur >= 0
    return desc


class _Sources:
    """What every child of a source chromosome shares, computed once per batch of sources rather
    than once per child (a GA generation makes CSize children of each tournament winner).

    For every source s and cut module r the free-face counts of the left and right trees are
    laid out flat in row ``s * n + r`` and summed once, so drawing L and R for a child is a
    binary search instead of an O(n) pass."""

    def __init__(self, cells: IntArray, parent: IntArray) -> None:
        size, n = parent.shape
        self.n = n
        x = cells[..., 0].astype(np.int32)
        y = cells[..., 1].astype(np.int32)
        self.x, self.y = x, y
        self.parent = parent
        face = link_faces(cells, parent)
        self.face = face
        nonroot = parent >= 0
        # Used faces as 4-bit masks: the link to the own parent plus one bit per child. Children
        # of one parent sit on distinct faces, so a sum of their bits is a bitwise or.
        used = np.where(nonroot, 1 << OPPOSITE_FACE[face], 0)
        parent_flat = (parent + (np.arange(size) * n)[:, None])[nonroot]
        used += np.bincount(parent_flat, weights=(1 << face[nonroot]), minlength=size * n).astype(np.int64).reshape(size, n)
        free = np.repeat((15 & ~used)[:, None, :], n, axis=1)  # (S, r, i)
        # Cutting r - parent(r) frees one face on each end (row r = 0, the root, is never drawn).
        s_idx, r_idx = np.nonzero(nonroot)
        free[s_idx, r_idx, r_idx] |= 1 << OPPOSITE_FACE[face[s_idx, r_idx]]
        free[s_idx, r_idx, parent[s_idx, r_idx]] |= 1 << face[s_idx, r_idx]
        desc = _descendants(parent)  # desc[s, r, i]: i is in the right tree of cut r
        count = _POPCOUNT[free]
        self.free = free.reshape(-1)
        self.desc = desc.reshape(size * n, n)
        self.left_count = np.where(desc, 0, count).reshape(-1)
        self.right_count = np.where(desc, count, 0).reshape(-1)
        self.left_cum = np.cumsum(self.left_count)
        self.right_cum = np.cumsum(self.right_count)
        # anc[s * n + i, j]: j is i or an ancestor of i.
        self.anc = np.ascontiguousarray(desc.transpose(0, 2, 1)).reshape(size * n, n)
        # Cells after k quarter turns about the origin, rows s * 4 + k.
        rot_x = _COS[None, :, None] * x[:, None, :] - _SIN[None, :, None] * y[:, None, :]
        rot_y = _SIN[None, :, None] * x[:, None, :] + _COS[None, :, None] * y[:, None, :]
        self.rot_x = rot_x.astype(np.int32).reshape(size * 4, n)
        self.rot_y = rot_y.astype(np.int32).reshape(size * 4, n)


def _pick_face(count: IntArray, cum: IntArray, free: IntArray, row: IntArray, n: int, rng: np.random.Generator):
    """A uniformly random free (module, face) pair of each child among the eligible modules.

    ``count`` / ``cum``: flat free-face counts of the eligible modules and their running sum;
    the child's modules are slots ``row * n .. row * n + n - 1``. Returns (module, face)."""
    first = row * n
    end = cum[first + n - 1]
    start = cum[first] - count[first]
    target = start + (rng.random(row.shape[0]) * (end - start)).astype(np.int64)
    index = np.searchsorted(cum, target, side="right")  # first slot whose sum exceeds target
    rank = target - (cum[index] - count[index])
    return index - first, _NTH_BIT[free[index], rank]


def _attempt(src: _Sources, which: IntArray, rng: np.random.Generator):
    """One crossover attempt for each child; child c comes from source ``which[c]``.

    Returns (cells, parent, feasible): feasible (B,) bool, and cells (F, n, 2), parent (F, n) of
    the F feasible children only."""
    size = which.shape[0]
    n = src.n
    rows = np.arange(size)
    r = rng.integers(1, n, size=size)
    row = which * n + r
    lm, lf = _pick_face(src.left_count, src.left_cum, src.free, row, n, rng)
    rm, rf = _pick_face(src.right_count, src.right_cum, src.free, row, n, rng)
    # Rotate the right tree by k quarter turns so face rf becomes OPPOSITE(lf), then translate
    # it so rm lands beside face lf of lm: new = target + rot_k(c) - rot_k(c_rm).
    k = (lf + 2 - rf) % 4
    right = src.desc[row]
    x = src.x[which]
    y = src.y[which]
    rot_x = src.rot_x[which * 4 + k]
    rot_y = src.rot_y[which * 4 + k]
    off_x = x[rows, lm] + FACE_STEPS[lf, 0] - rot_x[rows, rm]
    off_y = y[rows, lm] + FACE_STEPS[lf, 1] - rot_y[rows, rm]
    new_x = np.where(right, rot_x + off_x[:, None].astype(np.int32), x)
    new_y = np.where(right, rot_y + off_y[:, None].astype(np.int32), y)
    # Feasible when all cells are distinct (cells lie within 2n steps of module 1).
    key = new_x * np.int32(4 * n + 1) + new_y
    key.sort(axis=1)
    # Rows with a repeated key; a flat nonzero beats a row-wise any() on short rows.
    feasible = np.ones(size, dtype=bool)
    feasible[np.flatnonzero(key[:, 1:] == key[:, :-1]) // (n - 1)] = False
    # Re-root the right tree at rm (feasible rows only): on the path rm .. r each node's new
    # parent is its old child on the path, and rm's is lm.
    ok = np.flatnonzero(feasible)
    on_path = src.anc[which[ok] * n + rm[ok]] & right[ok]
    on_path[np.arange(ok.size), r[ok]] = False
    b, u = np.nonzero(on_path)
    parent = src.parent[which[ok]]
    parent[b, parent[b, u]] = u
    parent[np.arange(ok.size), rm[ok]] = lm[ok]
    cells = np.stack([new_x[ok], new_y[ok]], axis=-1).astype(np.int64)
    return cells, parent, feasible


def crossover_children(
    cells: npt.ArrayLike, parent: npt.ArrayLike, which: npt.ArrayLike, rng: np.random.Generator
) -> tuple[IntArray, IntArray]:
    """Crossover children (Alg. 3) of chosen chromosomes: child c of ``cells[which[c]]``.

    Parameters
    ----------
    cells : int array (S, n, 2)
        Grid cells of the source chromosomes, module 1 at (0, 0).
    parent : int array (S, n)
        0-based parents, root (module 1) -1.
    which : int array (B,)
        Source of each child (repeats allowed: a tournament winner makes CSize children).
    rng : numpy Generator

    Returns
    -------
    cells (B, n, 2), parent (B, n) of the children; module 1 stays the root at (0, 0).
    """
    cells = np.asarray(cells, dtype=np.int64)
    parent = np.asarray(parent, dtype=np.int64)
    which = np.asarray(which, dtype=np.int64).reshape(-1)
    if cells.ndim != 3 or cells.shape[2] != 2 or parent.shape != cells.shape[:2]:
        raise StructureError(f"need cells (S, n, 2) and parent (S, n), got {cells.shape} and {parent.shape}")
    size, n = parent.shape
    if n < 2:
        raise StructureError(f"crossover needs at least 2 modules, got {n}")
    if which.size and (which.min() < 0 or which.max() >= size):
        raise StructureError(f"source indices must lie in 0..{size - 1}")
    src = _Sources(cells, parent)
    out_cells = cells[which]
    out_parent = parent[which]
    todo = np.arange(which.size)
    for _ in range(MAX_ROUNDS):
        if todo.size == 0:
            return out_cells, out_parent
        new_cells, new_parent, ok = _attempt(src, which[todo], rng)
        out_cells[todo[ok]] = new_cells
        out_parent[todo[ok]] = new_parent
        todo = todo[~ok]
    raise StructureError(f"crossover found no feasible child in {MAX_ROUNDS} rounds")


def crossover_batch(cells: npt.ArrayLike, parent: npt.ArrayLike, rng: np.random.Generator) -> tuple[IntArray, IntArray]:
    """One crossover child of every chromosome of a batch (cells (B, n, 2), parent (B, n))."""
    parent = np.asarray(parent)
    return crossover_children(cells, parent, np.arange(parent.shape[0]), rng)


# ---------------------------------------------------------------------------------------------
# Per-chromosome reference: Alg. 3 literally, on one AIM (1-based, 0 = free).


def _tree_parents(aim: IntArray) -> list[int]:
    """0-based parents of the tree of ``aim`` rooted at module 1 (depth-first)."""
    n = aim.shape[0]
    parents = [-1] * n
    seen = [False] * n
    seen[0] = True
    stack = [0]
    while stack:
        i = stack.pop()
        for j in aim[i]:
            j = int(j) - 1
            if j >= 0 and not seen[j]:
                seen[j] = True
                parents[j] = i
                stack.append(j)
    return parents


def dfs_tree_search(aim: IntArray, r: int):
    """DFSTreeSearch of Alg. 3 for cut module r (0-based, not the root).

    Returns (LF, RF, DF): free (module, face) pairs of the left and right trees after deleting
    the cut link, and the cut link's two (module, face) ends, all 0-based.
    """
    parents = _tree_parents(aim)
    pr = parents[r]
    right = {r}
    stack = [r]
    while stack:
        i = stack.pop()
        for j in aim[i]:
            j = int(j) - 1
            if j >= 0 and j != pr and j not in right:
                right.add(j)
                stack.append(j)
    df = [(pr, int(np.flatnonzero(aim[pr] == r + 1)[0])), (r, int(np.flatnonzero(aim[r] == pr + 1)[0]))]
    cut = set(df)
    n = aim.shape[0]
    lf, rf = [], []
    for i in range(n):
        for p in range(4):
            if aim[i, p] == 0 or (i, p) in cut:
                (rf if i in right else lf).append((i, p))
    return lf, rf, df, sorted(right)


def crossover_given(aim: npt.ArrayLike, r: int, left: tuple[int, int], right_face: tuple[int, int]):
    """The child of one attempt with cut module r and faces L, R (0-based), or None if infeasible."""
    chr_ = np.array(aim, dtype=np.int64)
    _, _, df, right = dfs_tree_search(chr_, r)
    for i, p in df:  # delete the current docking connection
        chr_[i, p] = 0
    (lm, lf), (rm, rf) = left, right_face
    chr_[lm, lf] = rm + 1  # connect as a new tree
    chr_[rm, rf] = lm + 1
    k = (lf + 2 - rf) % 4  # rotate the small tree's faces so R sits opposite L
    for i in right:
        chr_[i] = np.roll(chr_[i], k)  # new[(q + k) % 4] = old[q]
    try:
        aim_to_tree(chr_)  # CheckFeasible: decodes, raises on overlap
    except StructureError:
        return None
    return chr_


def crossover_reference(aim: npt.ArrayLike, rng: np.random.Generator) -> IntArray:
    """One crossover child of one AIM by Alg. 3's while loop (plain Python; test oracle)."""
    aim = np.asarray(aim, dtype=np.int64)
    n = aim.shape[0]
    if n < 2:
        raise StructureError(f"crossover needs at least 2 modules, got {n}")
    for _ in range(MAX_ROUNDS):
        r = int(rng.integers(1, n))
        lf, rf, _, _ = dfs_tree_search(aim, r)
        left = lf[int(rng.integers(len(lf)))]
        right = rf[int(rng.integers(len(rf)))]
        child = crossover_given(aim, r, left, right)
        if child is not None:
            return child
    raise StructureError(f"crossover found no feasible child in {MAX_ROUNDS} attempts")
