"""The numba kernel behind `grid_astar`: A* over a flattened (C-order) voxel grid.

Kept apart from the Python wrapper so the wrapper stays readable and the compiled kernel is
cached on disk (`cache=True`) independently of it. Everything here takes plain arrays.

The per-call cost is O(cells visited) + O(weights), never O(grid): the wrapper hands in work
buffers it keeps per thread and reuses across calls, and the kernel only touches the entries
of the cells it reaches.

  * `state` (int64, one per cell) packs `gen << 32 | slot + 1`: `gen` is a generation number
    the wrapper bumps on every call, so a cell whose high half is not `gen` is unseen by this
    search and nothing needs clearing between searches; the low half is the cell's slot + 1
    in the open heap (an indexed binary heap with decrease-key), 0 once it is closed. One
    load per neighbour answers "seen? closed? where in the heap?". `g` (float64) and `parent`
    (int32) are only read for seen cells, so they need no initialisation either.
  * Traversability is read straight from the caller's bool grid; neighbours are bounds-checked
    on their unravelled (i, j, k) only when the expanded cell lies on the grid's border.
  * Weights come as open-addressing hash tables over the flat cell index (`build_hash`), sized
    to the number of weighted cells, so a lookup is O(1) and nothing is per-cell.
"""

from __future__ import annotations

import numba as nb
import numpy as np

FOUND = 0
NO_PATH = 1
PARTIAL = 2
CANCELLED = 3

CLOSED = -1
"""Decoded heap slot (low half of `state` minus one) of an expanded cell."""

_HASH_MULT = 2654435769
"""Knuth's 32-bit multiplicative (Fibonacci) hashing constant, ⌊2^32 / φ⌋."""


@nb.njit(cache=True, nogil=True, inline="always")
def _before(fa: float, ga: float, fb: float, gb: float) -> bool:
    # Order by f, then prefer the larger g (deeper node): fewer expansions on f-ties.
    return fa < fb or (fa == fb and ga > gb)


@nb.njit(cache=True, nogil=True)
def _sift_up(i, heap, state, base):
    f = heap[3 * i]
    gv = heap[3 * i + 1]
    node = heap[3 * i + 2]
    while i > 0:
        p = (i - 1) >> 1
        pf = heap[3 * p]
        pg = heap[3 * p + 1]
        if _before(f, gv, pf, pg):
            pn = heap[3 * p + 2]
            heap[3 * i] = pf
            heap[3 * i + 1] = pg
            heap[3 * i + 2] = pn
            state[int(pn)] = base + i + 1
            i = p
        else:
            break
    heap[3 * i] = f
    heap[3 * i + 1] = gv
    heap[3 * i + 2] = node
    state[int(node)] = base + i + 1


@nb.njit(cache=True, nogil=True)
def _sift_down(i, size, heap, state, base):
    f = heap[3 * i]
    gv = heap[3 * i + 1]
    node = heap[3 * i + 2]
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        cf = heap[3 * c]
        cg = heap[3 * c + 1]
        r = c + 1
        if r < size:
            rf = heap[3 * r]
            rg = heap[3 * r + 1]
            if _before(rf, rg, cf, cg):
                c = r
                cf = rf
                cg = rg
        if _before(cf, cg, f, gv):
            cn = heap[3 * c + 2]
            heap[3 * i] = cf
            heap[3 * i + 1] = cg
            heap[3 * i + 2] = cn
            state[int(cn)] = base + i + 1
            i = c
        else:
            break
    heap[3 * i] = f
    heap[3 * i + 1] = gv
    heap[3 * i + 2] = node
    state[int(node)] = base + i + 1


@nb.njit(cache=True, nogil=True, inline="always")
def heap_pop(heap, size, state, base):
    """Pop the best node of the (f, g, node) heap of `size` entries and mark it closed
    (`state[node] = base`); returns (node, size left)."""
    node = int(heap[2])
    size -= 1
    if size > 0:
        heap[0] = heap[3 * size]
        heap[1] = heap[3 * size + 1]
        heap[2] = heap[3 * size + 2]
        _sift_down(0, size, heap, state, base)
    state[node] = base
    return node, size


@nb.njit(cache=True, nogil=True)
def _hash_slot(key, bits):
    return ((key * _HASH_MULT) & 0xFFFFFFFF) >> (32 - bits)


@nb.njit(cache=True, nogil=True)
def build_hash(keys):
    """Open-addressing table over distinct non-negative int64 `keys` (< 2^32): returns
    (table_keys, table_rows), power-of-two sized at least twice len(keys), -1 marking empty
    slots; `table_rows` holds the key's index in `keys`."""
    bits = 1
    while (1 << bits) < 2 * len(keys):
        bits += 1
    size = 1 << bits
    table_keys = np.full(size, -1, dtype=np.int64)
    table_rows = np.full(size, -1, dtype=np.int32)
    mask = size - 1
    for r in range(len(keys)):
        s = _hash_slot(keys[r], bits)
        while table_keys[s] != -1:
            s = (s + 1) & mask
        table_keys[s] = keys[r]
        table_rows[s] = r
    return table_keys, table_rows


@nb.njit(cache=True, nogil=True)
def _hash_find(table_keys, table_rows, bits, key):
    """Row of `key` in a `build_hash` table, -1 when absent."""
    mask = len(table_keys) - 1
    s = _hash_slot(key, bits)
    while True:
        k = table_keys[s]
        if k == key:
            return table_rows[s]
        if k == -1:
            return -1
        s = (s + 1) & mask


@nb.njit(cache=True, nogil=True)
def _grow(a, size):
    # An explicit loop: `out[:size] = a[:size]` costs seconds of first-time compilation.
    out = np.empty(2 * len(a), dtype=a.dtype)
    for i in range(size):
        out[i] = a[i]
    return out


@nb.njit(cache=True, nogil=True)
def astar_search(
    trav,  # bool (N,) the C-order flattened traversable grid (read only)
    shape,  # int64 (3,) grid shape
    g,  # float64 (>= N,) cost from start (valid where seen)
    parent,  # int32 (>= N,) predecessor (valid where seen)
    state,  # int64 (>= N,) gen << 32 | heap slot + 1 (0: closed) where seen, see above
    gen,  # int in 1 .. 2^31 - 1: this search's generation, never used before with `state`
    heap,  # float64 (3 C,) open heap of (f, g, node) triples, grown when it could overflow
    offsets,  # int64 (26,) flat index offsets of ACTIONS
    actions,  # int64 (26, 3) ACTIONS
    lengths,  # float64 (26,) ‖a‖
    start,  # int: flat index
    goal,  # int: flat index
    pos_keys,  # int64 hash table of positionally weighted cells (`build_hash`), or dummy
    pos_rows,  # int32 matching rows into pos_values
    pos_bits,  # int: log2(len(pos_keys))
    pos_values,  # float64 (m,) ĥ per weighted cell (duplicates already summed)
    has_pos_weight,  # bool
    pos_in_cost,  # bool: positional weights are the cost of entering a cell, not part of h
    act_keys,  # int64 hash table of cells with action weights, or dummy
    act_rows,  # int32 matching rows into act_table
    act_bits,  # int
    act_table,  # float64 (m, 26) action weights
    has_action_weight,  # bool
    max_expansions,  # int64
    cancel,  # uint8 (1,): polled every `poll` expansions; non-zero stops the search
    poll,  # int
    guide,  # float64 (flat coarse grid): path distance to the goal per coarse cell, or dummy
    gparent,  # int32 (flat coarse grid): next coarse cell towards the goal, -1 for none
    gdims,  # int64 (3,) coarse grid shape
    gfac,  # int: fine cells per coarse cell along each axis
    use_guide,  # bool: h = max(Euclidean, `_guided`)
):
    """Run A*; returns (status, end node, expansions, heap): `end` is the goal or the best
    partial; `heap` is the (possibly grown) array the caller should keep for the next search.

    The heap interleaves (f, g, node) so a sift step touches one cache line, not three. The
    search loop (`_search`) stops with `_GROW` before the heap could overflow and is resumed
    here on a doubled array: reassigning the array inside the hot loop itself would halve its
    speed (reference counting on every iteration)."""
    plane = shape[1] * shape[2]
    nz = shape[2]
    gi = goal // plane
    gj = (goal - gi * plane) // nz
    gk = goal - gi * plane - gj * nz
    si = start // plane
    sj = (start - si * plane) // nz
    sk = start - si * plane - sj * nz
    best_d2 = (gi - si) ** 2 + (gj - sj) ** 2 + (gk - sk) ** 2

    g[start] = 0.0
    parent[start] = -1
    h0 = np.sqrt(float(best_d2))
    if use_guide:
        h0 = max(
            _octile(float(gi - si), float(gj - sj), float(gk - sk)),
            _guided(guide, gparent, gdims, gfac, si, sj, sk),
        )
    if has_pos_weight and not pos_in_cost:
        r = _hash_find(pos_keys, pos_rows, pos_bits, start)
        if r >= 0:
            h0 += pos_values[r]
    heap[0] = h0
    heap[1] = 0.0
    heap[2] = start
    state[start] = (gen << 32) + 1
    size = 1
    expansions = 0
    best = start
    while True:
        # int64, not the literals 1 and 0 numba's typing sees first: one build of _search, not two
        status, end, expansions, size, best, best_d2 = _search(
            trav, shape, g, parent, state, gen, heap, np.int64(size), np.int64(expansions),
            best, best_d2, offsets, actions, lengths, goal, pos_keys, pos_rows,
            pos_bits, pos_values, has_pos_weight, pos_in_cost, act_keys, act_rows, act_bits,
            act_table, has_action_weight, max_expansions, cancel, poll, guide, gparent, gdims,
            gfac, use_guide,
        )  # fmt: skip
        if status != _GROW:
            return status, end, expansions, heap
        heap = _grow(heap, 3 * size)


@nb.njit(cache=True, nogil=True, inline="always")
def in_grid(ci, cj, ck, actions, a, nx, ny, nz):
    """Whether move `a` from cell (ci, cj, ck) stays on the grid."""
    ni = ci + actions[a, 0]
    nj = cj + actions[a, 1]
    nk = ck + actions[a, 2]
    return 0 <= ni < nx and 0 <= nj < ny and 0 <= nk < nz


@nb.njit(cache=True, nogil=True, inline="always")
def step_cost(
    cost, row, a, act_table, nbr, pos_keys, pos_rows, pos_bits, pos_values, has_pos, in_cost
):  # fmt: skip
    """(cost, positional weight) of a move `a` into cell `nbr` that costs `cost` so far (g
    plus the move's length): the action weight of the cell's table `row` (-1: none) is added,
    and the positional weight of `nbr` too with `in_cost` (else it belongs to the heuristic).
    Shared by the position-only and the heading-aware searches, so both weigh alike."""
    if row >= 0:
        cost += act_table[row, a]
    extra = 0.0
    if has_pos:
        r = _hash_find(pos_keys, pos_rows, pos_bits, nbr)
        if r >= 0:
            extra = pos_values[r]
    if in_cost:
        cost += extra
    return cost, extra


_GROW = -1
"""Internal status of `_search`: the heap needs more room before the next expansion."""


GUIDE_WEIGHT = 1.05
"""The guided heuristic is scaled by this (weighted A*): among the many cells whose guided
f lies within the guide's rounding of the best, the search then goes deep along the way to
the goal instead of widening a band around it; ~10x fewer expansions for paths ~0.2 % longer
(tests/test_scale.py and benchmarks/bench_scale.py compare with the exact search)."""

_SQRT2_1 = np.sqrt(2.0) - 1.0
_SQRT3_2 = np.sqrt(3.0) - np.sqrt(2.0)


@nb.njit(cache=True, nogil=True, inline="always")
def _octile(di, dj, dk):
    """The length of a shortest obstacle-free path of the 26 moves (1, √2, √3) over the offset
    (di, dj, dk): exact on open floor, where the Euclidean distance undershoots by up to 8 %
    and A* then floods a room-wide lens of equally good cells."""
    a = abs(di)
    b = abs(dj)
    c = abs(dk)
    if a < b:
        a, b = b, a
    if b < c:
        b, c = c, b
    if a < b:
        a, b = b, a
    return a + _SQRT2_1 * b + _SQRT3_2 * c


@nb.njit(cache=True, nogil=True, inline="always")
def _guided(guide, gparent, gdims, gfac, i, j, k):
    """The coarse guide's estimate of the distance to the goal from fine cell (i, j, k), in
    fine voxels: straight to the centre of the next coarse cell towards the goal, then that
    cell's coarse distance (smooth inside a coarse cell, unlike the cell's own distance)."""
    plane = gdims[1] * gdims[2]
    c = ((i // gfac) * gdims[1] + j // gfac) * gdims[2] + k // gfac
    p = gparent[c]
    if p < 0:  # the goal's coarse cell (0) or one the goal cannot reach (inf)
        return guide[c] * gfac
    pi = p // plane
    pj = (p - pi * plane) // gdims[2]
    pk = p - pi * plane - pj * gdims[2]
    half = 0.5 * (gfac - 1)
    di = i - (pi * gfac + half)
    dj = j - (pj * gfac + half)
    dk = k - (pk * gfac + half)
    return guide[p] * gfac + _octile(di, dj, dk)


@nb.njit(cache=True, nogil=True)
def _search(
    trav, shape, g, parent, state, gen, heap, size, expansions,
    best, best_d2, offsets, actions, lengths, goal, pos_keys, pos_rows, pos_bits, pos_values,
    has_pos_weight, pos_in_cost, act_keys, act_rows, act_bits, act_table, has_action_weight,
    max_expansions, cancel, poll, guide, gparent, gdims, gfac, use_guide,
):  # fmt: skip
    """The A* loop from a given open heap; see `astar_search` for the arguments. Returns
    (status, end, expansions, size, best, best_d2)."""
    nx = shape[0]
    ny = shape[1]
    nz = shape[2]
    plane = ny * nz
    gi = goal // plane
    gj = (goal - gi * plane) // nz
    gk = goal - gi * plane - gj * nz
    capacity = len(heap) // 3
    base = gen << 32
    while size > 0:
        if size + 26 > capacity:  # one expansion pushes at most 26 cells
            return _GROW, goal, expansions, size, best, best_d2
        if expansions % poll == 0 and cancel[0] != 0:
            return CANCELLED, goal, expansions, size, best, best_d2
        if expansions >= max_expansions:
            return PARTIAL, best, expansions, size, best, best_d2
        cur, size = heap_pop(heap, size, state, base)
        expansions += 1
        if cur == goal:
            return FOUND, goal, expansions, size, best, best_d2

        ci = cur // plane
        cj = (cur - ci * plane) // nz
        ck = cur - ci * plane - cj * nz
        d2 = (gi - ci) ** 2 + (gj - cj) ** 2 + (gk - ck) ** 2
        if d2 < best_d2:
            best_d2 = d2
            best = cur
        interior = 0 < ci < nx - 1 and 0 < cj < ny - 1 and 0 < ck < nz - 1
        gcur = g[cur]
        row = -1
        if has_action_weight:
            row = _hash_find(act_keys, act_rows, act_bits, cur)
        for a in range(26):
            if not interior and not in_grid(ci, cj, ck, actions, a, nx, ny, nz):
                continue
            nbr = cur + offsets[a]
            if not trav[nbr]:
                continue
            v = state[nbr]
            seen = (v >> 32) == gen
            p = (v & 0xFFFFFFFF) - 1 if seen else -2
            cost, extra = step_cost(
                gcur + lengths[a], row, a, act_table, nbr, pos_keys, pos_rows, pos_bits,
                pos_values, has_pos_weight, pos_in_cost,
            )  # fmt: skip
            # A closed cell is reopened when a cheaper way to it turns up: with positional
            # weights in the heuristic, h is inconsistent and the first closing may be wrong.
            if seen and cost >= g[nbr] - (1e-9 if p == CLOSED else 0.0):
                continue
            if use_guide and p == CLOSED:
                # The guide is inconsistent by design (it stands in for the true distance);
                # reopening every cell it misjudged by a hair costs more than it gains.
                continue
            di = gi - ci - actions[a, 0]
            dj = gj - cj - actions[a, 1]
            dk = gk - ck - actions[a, 2]
            if use_guide:
                h = GUIDE_WEIGHT * max(
                    _octile(float(di), float(dj), float(dk)),
                    _guided(
                        guide, gparent, gdims, gfac, ci + actions[a, 0], cj + actions[a, 1],
                        ck + actions[a, 2],
                    ),
                )  # fmt: skip
            else:
                h = np.sqrt(float(di * di + dj * dj + dk * dk))
            f = cost + h
            if not pos_in_cost:
                f += extra
            g[nbr] = cost
            parent[nbr] = cur
            if p < 0:  # new, or closed and reopened
                i = size
                size += 1
            else:
                i = p
            heap[3 * i] = f
            heap[3 * i + 1] = cost
            heap[3 * i + 2] = nbr
            _sift_up(i, heap, state, base)
    return NO_PATH, goal, expansions, size, best, best_d2


@nb.njit(cache=True, nogil=True)
def trace_path(parent, end):
    """The chain of flat indices from the start to `end`, start first."""
    n = 0
    v = end
    while v != -1:
        n += 1
        v = parent[v]
    out = np.empty(n, dtype=np.int64)
    v = end
    for i in range(n - 1, -1, -1):
        out[i] = v
        v = parent[v]
    return out
