"""Tree operators of the GA (paper Sec. IV-B): serial-chain initialisation and Crossover (Alg. 3).

A chromosome is an AIM tree rooted at module 1. Populations are stored as

* ``cells``  int array (P, n, 2): grid cell of every module, module 1 at (0, 0);
* ``parent`` int array (P, n): 0-based parent of every module, ``parent[:, 0] = -1``;

which is a bijection with the AIM (:func:`~modquad_common.structure.tree_to_aim` /
:func:`~modquad_common.structure.aim_to_tree`). Every operator here works on a whole batch at once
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

The batched form retries only the failed children (several attempts at once for the last few,
keeping each child's first feasible one), so every child has exactly the law of the per-child
loop. The work shared by all children of one source (free faces, subtrees, depth-first order,
rotated cells) is done once per source; one attempt then costs O(n) numpy work per child.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from modquad_common.errors import StructureError
from modquad_common.structure import aim_to_tree, FACE_STEPS, OPPOSITE_FACE

IntArray = npt.NDArray[np.int64]

# Face index of a unit step (dx, dy), looked up at (dx + 1) * 3 + (dy + 1); -1 for non-steps.
_STEP_TO_FACE = np.full(9, -1, dtype=np.int64)
for _p, (_dx, _dy) in enumerate(FACE_STEPS):
    _STEP_TO_FACE[(_dx + 1) * 3 + (_dy + 1)] = _p
# cos / sin of k quarter turns counter-clockwise (face p -> p + 1).
_COS = np.array([1, 0, -1, 0], dtype=np.int64)
_SIN = np.array([0, 1, 0, -1], dtype=np.int64)
# Free faces are 4-bit masks (bit p = face p): their popcount, and the mask as 4 booleans.
_POPCOUNT = np.array([bin(m).count("1") for m in range(16)], dtype=np.int32)
_FACE_BITS = (np.arange(16)[:, None] >> np.arange(4)[None, :]) & 1 == 1  # (16, 4) bool
# x steps then y steps of the faces, for flat lookups.
_STEP_KEY = np.concatenate([FACE_STEPS[:, 0], FACE_STEPS[:, 1]]).astype(np.int64)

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
    """(P, n, n) bool: ``desc[b, r, i]`` is True when module i is r or below r in tree b."""
    return np.ascontiguousarray(_ancestors(parent).transpose(0, 2, 1))


def _ancestors(parent: IntArray) -> npt.NDArray[np.bool_]:
    """(P, n, n) bool: ``anc[b, i, j]`` is True when module j is i or an ancestor of i.

    Pointer doubling: with ``anc`` holding the ancestors closer than 2^k and ``jump`` the
    2^k-th ancestor, ``anc(i) | anc(jump(i))`` holds those closer than 2^(k+1); log2(n) rounds.
    Row P * n is a sentinel above every root (no ancestors, its own parent).
    """
    size, n = parent.shape
    total = size * n
    jump = np.append(
        np.where(parent < 0, total, parent + (np.arange(size) * n)[:, None]).ravel(), total
    )
    anc = np.zeros((total + 1, n), dtype=bool)
    anc[np.arange(total), np.tile(np.arange(n), size)] = True
    span = 1
    while span < n:
        anc |= anc[jump]
        jump = jump[jump]
        span *= 2
    return anc[:total].reshape(size, n, n)


class _Sources:
    """What every child of a source chromosome shares, computed once per batch of sources rather
    than once per child (a GA generation makes CSize children of each tournament winner).

    The modules of each source are put in depth-first order (``pos``), where every subtree is a
    contiguous block; the AIM-free (module, face) pairs are listed in that order (``faces``), so
    the free faces of the right tree of any cut r are one contiguous run and those of the left
    tree the rest: drawing L and R uniformly is a few lookups per child.
    """

    def __init__(self, cells: IntArray, parent: IntArray) -> None:
        size, n = parent.shape
        self.n = n
        self.parent = parent
        face = link_faces(cells, parent)
        self.face = face
        nonroot = parent >= 0
        # Used faces as 4-bit masks: the link to the own parent plus one bit per child. Children
        # of one parent sit on distinct faces, so a sum of their bits is a bitwise or.
        used = np.where(nonroot, 1 << OPPOSITE_FACE[face], 0)
        parent_flat = (parent + (np.arange(size) * n)[:, None])[nonroot]
        used += (
            np.bincount(parent_flat, weights=(1 << face[nonroot]), minlength=size * n)
            .astype(np.int64)
            .reshape(size, n)
        )
        free = 15 & ~used  # (S, n) 4-bit masks, full tree
        anc = _ancestors(parent)
        self.anc = anc.reshape(size * n, n)  # row s * n + i: i and its ancestors
        desc = np.ascontiguousarray(
            anc.transpose(0, 2, 1)
        )  # desc[s, r, i]: i is in the right tree of cut r
        self.desc = desc.reshape(size * n, n)
        # Depth-first positions: pos(i) = pos(parent) + 1 + sizes of the earlier siblings.
        subtree = desc.sum(axis=2)  # (S, n)
        sibling = (parent[:, None, :] == parent[:, :, None]) & (
            np.arange(n)[None, :] < np.arange(n)[:, None]
        )
        earlier = np.einsum("sij,sj->si", sibling.astype(np.float64), subtree.astype(np.float64))
        step = np.where(nonroot, 1.0 + earlier, 0.0)
        pos = np.rint(np.einsum("sj,sji->si", step, desc.astype(np.float64))).astype(np.int64)
        order = np.empty_like(pos)
        order[np.arange(size)[:, None], pos] = np.arange(n)[None, :]
        self.pos = pos
        self.subtree = subtree
        # Free pairs coded module * 4 + face, in depth-first order, and the running count of
        # free pairs before each position (before[s, p], p = 0..n).
        free_ord = free[np.arange(size)[:, None], order]
        count = _POPCOUNT[free_ord].astype(np.int64)
        self.before = np.concatenate(
            [np.zeros((size, 1), dtype=np.int64), np.cumsum(count, axis=1)], axis=1
        )
        s_idx, slot = np.nonzero(_FACE_BITS[free_ord].reshape(size, 4 * n))
        faces = np.zeros((size, 4 * n), dtype=np.int64)
        start = np.cumsum(self.before[:, n]) - self.before[:, n]
        faces[s_idx, np.arange(s_idx.size) - start[s_idx]] = order[s_idx, slot >> 2] * 4 + (
            slot & 3
        )
        self.faces = faces.reshape(-1)
        # Cells packed as one int32 key x * W + y (W > the span of any layout, offset so keys
        # stay positive), and after k quarter turns about the origin (rows s * 4 + k).
        self.width = 4 * n + 1
        self.shift = 2 * n
        x = cells[..., 0]
        y = cells[..., 1]
        self.key = ((x + self.shift) * self.width + (y + self.shift)).astype(np.int32)
        rot_x = _COS[None, :, None] * x[:, None, :] - _SIN[None, :, None] * y[:, None, :]
        rot_y = _SIN[None, :, None] * x[:, None, :] + _COS[None, :, None] * y[:, None, :]
        self.rot_key = (rot_x * self.width + rot_y).astype(np.int32).reshape(size * 4, n)

    def unpack(self, key: np.ndarray) -> IntArray:
        """Cells (..., n, 2) int64 of packed keys."""
        x, y = np.divmod(key.astype(np.int64), self.width)
        return np.stack([x - self.shift, y - self.shift], axis=-1)

    def pick_faces(
        self, which: IntArray, row: IntArray, rng: np.random.Generator
    ) -> tuple[IntArray, IntArray, IntArray, IntArray]:
        """Uniform L in LF and R in RF for cut r of source ``which`` (``row = which * n + r``):
        (lm, lf, rm, rf). Flat indices throughout: 1-D takes beat 2-D fancy indexing.
        """
        n = self.n
        r = row - which * n
        first = which * (n + 1)
        before = self.before.ravel()
        lo = before[first + self.pos.ravel()[row]]  # right tree's free pairs: faces[lo:hi]
        hi = before[first + self.pos.ravel()[row] + self.subtree.ravel()[row]]
        total = before[first + n]
        fr = self.face.ravel()[row]
        base = which * 4 * n
        last = base + 4 * n - 1
        # RF = faces[lo:hi] + the cut face of r; LF = faces[:lo] + faces[hi:] + the cut face of
        # parent(r).
        inner = hi - lo
        u = rng.random((2, which.shape[0]))
        j = (u[0] * (inner + 1)).astype(np.int64)
        code = self.faces[np.minimum(base + lo + j, last)]
        right = np.where(j < inner, code, r * 4 + OPPOSITE_FACE[fr])
        j = (u[1] * (total - inner + 1)).astype(np.int64)
        code = self.faces[np.minimum(base + np.where(j < lo, j, j + inner), last)]
        left = np.where(j < total - inner, code, self.parent.ravel()[row] * 4 + fr)
        return left >> 2, left & 3, right >> 2, right & 3


def _attempt(
    src: _Sources, which: IntArray, rng: np.random.Generator
) -> tuple[npt.NDArray[np.bool_], IntArray, IntArray]:
    """One crossover attempt for each row; row c comes from source ``which[c]``.

    Returns (feasible (B,) bool, packed cell keys (F, n), parent (F, n)) of the F feasible
    children in row order.
    """
    size = which.shape[0]
    n = src.n
    rows = np.arange(size)
    r = rng.integers(1, n, size=size)
    row = which * n + r
    lm, lf, rm, rf = src.pick_faces(which, row, rng)
    # Rotate the right tree by k quarter turns so face rf becomes OPPOSITE(lf), then translate
    # it so rm lands beside face lf of lm: new = target + rot_k(c) - rot_k(c_rm), in keys.
    k = (lf + 2 - rf) % 4
    right = src.desc[row]
    key = src.key[which]
    moved = src.rot_key[which * 4 + k]
    flat_lm = rows * n + lm
    offset = (
        key.ravel()[flat_lm]
        + _STEP_KEY[lf] * src.width
        + _STEP_KEY[lf + 4]
        - moved.ravel()[rows * n + rm]
    )
    moved += offset.astype(np.int32)[:, None]
    moved -= key
    moved *= right  # arithmetic blend: np.where with an irregular mask is ~5x slower here
    new_key = key + moved
    # Feasible when all cells are distinct: compare neighbours of the row-sorted keys on the
    # flat array (contiguous, faster than per-row slices), ignoring pairs across rows.
    ordered = np.sort(new_key, axis=1).ravel()
    clash = np.flatnonzero(ordered[1:] == ordered[:-1])
    feasible = np.ones(size, dtype=bool)
    feasible[clash[clash % n != n - 1] // n] = False
    # Re-root the right tree at rm (feasible rows only): on the path rm .. r each node's new
    # parent is its old child on the path, and rm's is lm.
    ok = np.flatnonzero(feasible)
    m = ok.size
    on_path = src.anc[which[ok] * n + rm[ok]] & right[ok]
    on_path.ravel()[np.arange(m) * n + r[ok]] = False
    flat_u = np.flatnonzero(on_path)
    parent = src.parent[which[ok]]
    flat_parent = parent.ravel()
    # flat index of parent[b, parent[b, u]] is b * n + parent[b, u] = flat_u - u + parent.
    flat_parent[flat_u - flat_u % n + flat_parent[flat_u]] = flat_u % n
    flat_parent[np.arange(m) * n + rm[ok]] = lm[ok]
    return feasible, new_key[ok], parent


#: Rows per retry round once few children are left: each pending child then gets several
#: attempts at once and keeps its first feasible one, which is the same law as one-by-one
#: retries but saves numpy call overhead on the long tail of hard chromosomes.
_TAIL_ROWS = 1024
_MAX_ATTEMPTS = 64


def crossover_children(
    cells: npt.ArrayLike, parent: npt.ArrayLike, which: npt.ArrayLike, rng: np.random.Generator
) -> tuple[IntArray, IntArray]:
    """Crossover children (Alg. 3) of chosen chromosomes: child c of ``cells[which[c]]``.

    Parameters
    ----------
    cells : int array (S, n, 2)
        Grid cells of the source chromosomes (any translation; children have module 1 at (0, 0)).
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
        raise StructureError(
            f"need cells (S, n, 2) and parent (S, n), got {cells.shape} and {parent.shape}"
        )
    size, n = parent.shape
    if n < 2:
        raise StructureError(f"crossover needs at least 2 modules, got {n}")
    if which.size and (which.min() < 0 or which.max() >= size):
        raise StructureError(f"source indices must lie in 0..{size - 1}")
    cells = cells - cells[:, :1]  # module 1 at (0, 0): the packed cell keys assume it
    src = _Sources(cells, parent)
    out_key = src.key[which]
    out_parent = parent[which]
    todo = np.arange(which.size)
    for _ in range(MAX_ROUNDS):
        if todo.size == 0:
            return src.unpack(out_key), out_parent
        tries = int(np.clip(_TAIL_ROWS // todo.size, 1, _MAX_ATTEMPTS))
        feasible, new_key, new_parent = _attempt(src, np.repeat(which[todo], tries), rng)
        if tries == 1:
            out_key[todo[feasible]] = new_key
            out_parent[todo[feasible]] = new_parent
            todo = todo[~feasible]
            continue
        # Keep each child's first feasible attempt (attempts of a child are consecutive rows).
        feasible = feasible.reshape(todo.size, tries)
        done = feasible.any(axis=1)
        first = np.argmax(feasible, axis=1)
        slot = (np.cumsum(feasible.ravel()) - 1).reshape(todo.size, tries)
        chosen = slot[done, first[done]]
        out_key[todo[done]] = new_key[chosen]
        out_parent[todo[done]] = new_parent[chosen]
        todo = todo[~done]
    raise StructureError(f"crossover found no feasible child in {MAX_ROUNDS} rounds")


def crossover_batch(
    cells: npt.ArrayLike, parent: npt.ArrayLike, rng: np.random.Generator
) -> tuple[IntArray, IntArray]:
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


def dfs_tree_search(
    aim: IntArray, r: int
) -> tuple[list[tuple[int, int]], list[tuple[int, int]], list[tuple[int, int]], list[int]]:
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
    df = [
        (pr, int(np.flatnonzero(aim[pr] == r + 1)[0])),
        (r, int(np.flatnonzero(aim[r] == pr + 1)[0])),
    ]
    cut = set(df)
    n = aim.shape[0]
    lf: list[tuple[int, int]] = []
    rf: list[tuple[int, int]] = []
    for i in range(n):
        for p in range(4):
            if aim[i, p] == 0 or (i, p) in cut:
                (rf if i in right else lf).append((i, p))
    return lf, rf, df, sorted(right)


def crossover_given(
    aim: npt.ArrayLike, r: int, left: tuple[int, int], right_face: tuple[int, int]
) -> IntArray | None:
    """The child of one attempt with cut module r and faces L, R (0-based), or None if
    infeasible.
    """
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
