"""The numba kernel of `heading_astar`: A* over (cell, heading) nodes, with a body-aware
position-only cost-to-go as its heuristic.

Node key = flat cell index * H + heading. The grid may hold 10^8 cells and 16 headings, so
nothing is per node: the nodes a search reaches live in an open-addressing hash table (keys,
g, parent key, heap slot), grown by the caller's loop (`search`) when half full. The heap is
`_astar_kernel`'s interleaved (f, g, table row) heap with its sift functions, on the table's
slot array with base 0 (slot + 1 while open, 0 once closed).

Per cell (the per-thread buffers of `grid_astar`, indexed by flat cell, gen-stamped) the
kernel keeps the cell's heading mask (bit h: the body's footprint fits at heading h; in the
int32 `parent` buffer) and the heuristic: the exact cost-to-go of a relaxed, position-only
graph in which a move between two cells is allowed only when some heading fits at both, at
the cheapest such heading's cost. Every heading-aware move keeps its heading, so it is such a
move, and turns cost >= 0: the relaxed distance is admissible and consistent, and it already
knows the passages the body fits at no heading or cannot carry one heading through (a
dog-leg whose arms share none), where the plain position-only distance lets the search flood
every heading of every cell nearer than the detour. It is computed lazily, as in reverse
resumable A* (Silver 2005): a search from the goal towards the start, resumed whenever the
forward search asks for a cell it has not closed yet.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._astar_kernel import (
    CANCELLED,
    FOUND,
    GUIDE_WEIGHT,
    NO_PATH,
    PARTIAL,
    _grow,
    _guided,
    _hash_find,
    _hash_slot,
    _octile,
    _sift_down,
    _sift_up,
    in_grid,
    step_cost,
)

__all__ = ["CANCELLED", "FOUND", "NO_PATH", "PARTIAL", "fits", "search", "trace"]

_GROW = -1
_LOW = 0xFFFFFFFF
_UNQUEUED = 0xFFFFFFFF
"""Low half of a cell's state: seen (its mask is known), never queued by the backward search."""


@nb.njit(cache=True, nogil=True, inline="always")
def _bands(occ, i, j, k, rise_n, above_n, trunk_lo):
    """(lowest stance layer, lowest trunk layer, top layer) checked around trunk cell (i, j, k)."""
    nz = occ.shape[2]
    below = -1
    for z in range(k - 1, -1, -1):
        if occ[i, j, z]:
            below = z
            break
    return min(below + 1 + rise_n, k), max(k - trunk_lo, 0), min(k + above_n, nz - 1)


@nb.njit(cache=True, nogil=True)
def _free(occ, i, j, offs, lo_row, hi_row, lo_s, lo_t, hi):
    """Whether the footprint rows offs[lo_row:hi_row] (di, dj, kind) around column (i, j) are
    free over their bands; columns outside the grid count as free, as in the standable map.
    Kind 2 (the union mask) checks both bands."""
    nx, ny, _ = occ.shape
    for r in range(lo_row, hi_row):
        a = i + offs[r, 0]
        b = j + offs[r, 1]
        if a < 0 or a >= nx or b < 0 or b >= ny:
            continue
        kind = offs[r, 2]
        lo = lo_s if kind == 0 else (lo_t if kind == 1 else min(lo_s, lo_t))
        for z in range(lo, hi + 1):
            if occ[a, b, z]:
                return False
    return True


@nb.njit(cache=True, nogil=True)
def fits(occ, i, j, k, offs, lo_row, hi_row, rise_n, above_n, trunk_lo):
    """Whether the footprint rows offs[lo_row:hi_row] (di, dj, kind) around trunk cell
    (i, j, k) are free of occupied voxels over their bands (see `mapping.footprint`)."""
    lo_s, lo_t, hi = _bands(occ, i, j, k, rise_n, above_n, trunk_lo)
    return _free(occ, i, j, offs, lo_row, hi_row, lo_s, lo_t, hi)


@nb.njit(cache=True, nogil=True)
def _mask(occ, i, j, k, offs, hstart, union, rise_n, above_n, trunk_lo):
    """Bit h set where the footprint fits at heading h. The union of all headings' columns
    is tried first: in the open it fits, and one check stands for all of them."""
    nh = len(hstart) - 1
    lo_s, lo_t, hi = _bands(occ, i, j, k, rise_n, above_n, trunk_lo)
    if _free(occ, i, j, union, 0, len(union), lo_s, lo_t, hi):
        return (1 << nh) - 1
    m = 0
    for h in range(nh):
        if _free(occ, i, j, offs, hstart[h], hstart[h + 1], lo_s, lo_t, hi):
            m |= 1 << h
    return m


@nb.njit(cache=True, nogil=True)
def _new_mask(c, occ, plane, nz, fp, bstate, bmask, base):
    """The heading mask of cell c, computed and stamped (unqueued): `_known_mask`'s slow
    path, a call of its own so that the fast path touches no footprint array."""
    offs, hstart, union, rise_n, above_n, trunk_lo, s_flat, s_bits = fp
    ci = c // plane
    cj = (c - ci * plane) // nz
    m = _mask(occ, ci, cj, c - ci * plane - cj * nz, offs, hstart, union, rise_n, above_n,
              trunk_lo)  # fmt: skip
    if c == s_flat:
        m |= s_bits  # the robot stands there as it is
    bmask[c] = m
    bstate[c] = base + _UNQUEUED
    return m


@nb.njit(cache=True, nogil=True, inline="always")
def _known_mask(c, occ, plane, nz, fp, bstate, bmask, base):
    """The heading mask of cell c, computed when first asked for."""
    if (bstate[c] >> 32) == (base >> 32):
        return bmask[c]
    return _new_mask(c, occ, plane, nz, fp, bstate, bmask, base)


@nb.njit(cache=True, nogil=True, inline="always")
def _edge(m, a, full, lengths, mult):
    """Relaxed cost of move `a` between cells whose masks share the headings `m`."""
    if m == full:
        return lengths[a]
    best = np.inf
    for h in range(mult.shape[0]):
        if (m >> h) & 1 and mult[h, a] < best:
            best = mult[h, a]
    return best


@nb.njit(cache=True, nogil=True)
def _resume(target, trav, occ, shape, fp, offsets, actions, lengths, mult, bg, bstate, bmask,
            base, bheap, bsize, bexp, si, sj, sk, guide, cancel, poll):  # fmt: skip
    """Run the backward search until cell `target` is closed. Returns (status, size,
    expansions): FOUND (closed), NO_PATH (the open heap ran dry first), CANCELLED, or _GROW
    (the heap needs room). Predecessors are relaxed: a move a from p into the expanded cell."""
    nx = shape[0]
    ny = shape[1]
    nz = shape[2]
    plane = ny * nz
    full = (1 << mult.shape[0]) - 1
    gtab, gnext, gdims, gfac, use_guide = guide
    capacity = len(bheap) // 3
    while True:
        v = bstate[target]
        if (v >> 32) == (base >> 32) and (v & _LOW) == 0:
            return FOUND, bsize, bexp
        if bsize == 0:
            return NO_PATH, bsize, bexp
        if bsize + 26 > capacity:
            return _GROW, bsize, bexp
        if bexp % poll == 0 and cancel[0] != 0:
            return CANCELLED, bsize, bexp
        cur = int(bheap[2])
        bsize -= 1
        if bsize > 0:
            bheap[0] = bheap[3 * bsize]
            bheap[1] = bheap[3 * bsize + 1]
            bheap[2] = bheap[3 * bsize + 2]
            _sift_down(0, bsize, bheap, bstate, base)
        bstate[cur] = base
        bexp += 1
        ci = cur // plane
        cj = (cur - ci * plane) // nz
        ck = cur - ci * plane - cj * nz
        mcur = bmask[cur]
        gcur = bg[cur]
        for a in range(26):  # p = cur - actions[a]
            pi = ci - actions[a, 0]
            pj = cj - actions[a, 1]
            pk = ck - actions[a, 2]
            if not (0 <= pi < nx and 0 <= pj < ny and 0 <= pk < nz):
                continue
            p = cur - offsets[a]
            if not trav[p]:
                continue
            common = _known_mask(p, occ, plane, nz, fp, bstate, bmask, base) & mcur
            if common == 0:
                continue
            low = bstate[p] & _LOW
            if low == 0:
                continue  # closed: exact (consistent ordering) or guided (never reopened)
            cost = gcur + _edge(common, a, full, lengths, mult)
            if low != _UNQUEUED and cost >= bg[p]:
                continue
            h = _octile(float(si - pi), float(sj - pj), float(sk - pk))
            if use_guide:
                h = GUIDE_WEIGHT * max(h, _guided(gtab, gnext, gdims, gfac, pi, pj, pk))
            bg[p] = cost
            if low == _UNQUEUED:
                i = bsize
                bsize += 1
            else:
                i = low - 1
            bheap[3 * i] = cost + h
            bheap[3 * i + 1] = cost
            bheap[3 * i + 2] = p
            _sift_up(i, bheap, bstate, base)


@nb.njit(cache=True, nogil=True)
def _find_or_add(keys, bits, key):
    """Row of `key` in the table and whether it was added now."""
    mask = len(keys) - 1
    s = _hash_slot(key, bits)
    while True:
        k = keys[s]
        if k == key:
            return s, False
        if k == -1:
            keys[s] = key
            return s, True
        s = (s + 1) & mask


@nb.njit(cache=True, nogil=True)
def _rehash(keys, g, parent, slot, heap, size):
    """The table at twice the size; the heap's rows are renumbered (in place)."""
    n = 2 * len(keys)
    bits = 1
    while (1 << bits) < n:
        bits += 1
    nk = np.full(n, -1, np.int64)
    ng = np.empty(n, np.float64)
    npar = np.empty(n, np.int64)
    nslot = np.zeros(n, np.int64)
    where = np.full(len(keys), -1, np.int64)
    for r in range(len(keys)):
        if keys[r] != -1:
            s, _ = _find_or_add(nk, bits, keys[r])
            ng[s] = g[r]
            npar[s] = parent[r]
            nslot[s] = slot[r]
            where[r] = s
    for i in range(size):
        heap[3 * i + 2] = where[int(heap[3 * i + 2])]
    return nk, ng, npar, nslot, bits


@nb.njit(cache=True, nogil=True)
def search(
    trav, occ, shape, fp, starts, goal, offsets, actions, lengths, mult, turn_cost,
    bg, bstate, bmask, bgen, bheap, use_field, weight, guide,
    pos_keys, pos_rows, pos_bits, pos_values, has_pos, pos_in_cost,
    act_keys, act_rows, act_bits, act_table, has_act,
    max_expansions, cancel, poll, capacity,
):  # fmt: skip
    """A* from the start nodes `starts` (node keys, cost 0) to any heading of cell `goal`.
    `fp` = (offsets, heading row ranges, union rows, rise_n, above_n, trunk_lo, start cell,
    start heading bits) of the footprint: a node is generated only where its heading is in
    its cell's mask (the start cell's mask includes the start bits: the robot stands there as
    it is). `use_field`: the relaxed cost-to-go heuristic (module docstring), else the octile
    distance. Returns (status, end key, expansions, table keys, g, parent keys, table bits,
    backward expansions, backward heap)."""
    nx = shape[0]
    ny = shape[1]
    nz = shape[2]
    plane = ny * nz
    nh = mult.shape[0]
    gi = goal // plane
    gj = (goal - gi * plane) // nz
    gk = goal - gi * plane - gj * nz
    s_flat = fp[6]
    si = s_flat // plane
    sj = (s_flat - si * plane) // nz
    sk = s_flat - si * plane - sj * nz
    base = bgen << 32
    bsize = 0
    bexp = 0
    if use_field and _known_mask(goal, occ, plane, nz, fp, bstate, bmask, base) != 0:
        bg[goal] = 0.0
        bheap[0] = _octile(float(si - gi), float(sj - gj), float(sk - gk))
        bheap[1] = 0.0
        bheap[2] = goal
        _sift_up(0, bheap, bstate, base)
        bsize = 1
    bits = 1
    while (1 << bits) < capacity:
        bits += 1
    keys = np.full(1 << bits, -1, np.int64)
    g = np.empty(1 << bits, np.float64)
    parent = np.empty(1 << bits, np.int64)
    slot = np.zeros(1 << bits, np.int64)
    heap = np.empty(3 * 4096, np.float64)
    size = 0
    count = 0
    mask = _known_mask(s_flat, occ, plane, nz, fp, bstate, bmask, base)
    for n in range(len(starts)):  # f = 0: they are expanded first, all of them
        if (mask >> (starts[n] - s_flat * nh)) & 1:
            r, _ = _find_or_add(keys, bits, starts[n])
            count += 1
            g[r] = 0.0
            parent[r] = -1
            heap[3 * size] = 0.0
            heap[3 * size + 1] = 0.0
            heap[3 * size + 2] = r
            size += 1
            _sift_up(size - 1, heap, slot, 0)
    best = starts[0]
    best_d2 = (gi - si) ** 2 + (gj - sj) ** 2 + (gk - sk) ** 2
    expansions = 0
    while size > 0:
        if 2 * (count + 28) > len(keys):
            keys, g, parent, slot, bits = _rehash(keys, g, parent, slot, heap, size)
        if 3 * (size + 28) > len(heap):
            heap = _grow(heap, 3 * size)
        if expansions % poll == 0 and cancel[0] != 0:
            return CANCELLED, -1, expansions, keys, g, parent, bits, bexp, bheap
        if expansions >= max_expansions:
            return PARTIAL, best, expansions, keys, g, parent, bits, bexp, bheap
        r = int(heap[2])
        size -= 1
        if size > 0:
            heap[0] = heap[3 * size]
            heap[1] = heap[3 * size + 1]
            heap[2] = heap[3 * size + 2]
            _sift_down(0, size, heap, slot, 0)
        slot[r] = 0
        key = keys[r]
        c = key // nh
        h = key - c * nh
        ci = c // plane
        cj = (c - ci * plane) // nz
        ck = c - ci * plane - cj * nz
        expansions += 1
        if c == goal:
            return FOUND, key, expansions, keys, g, parent, bits, bexp, bheap
        d2 = (gi - ci) ** 2 + (gj - cj) ** 2 + (gk - ck) ** 2
        if d2 < best_d2:
            best_d2 = d2
            best = key
        gcur = g[r]
        row = -1
        if has_act:
            row = _hash_find(act_keys, act_rows, act_bits, c)
        for m in range(28):
            if m < 26:
                if not in_grid(ci, cj, ck, actions, m, nx, ny, nz):
                    continue
                nc = c + offsets[m]
                if not trav[nc]:
                    continue
                nhd = h
                cost, extra = step_cost(
                    gcur + mult[h, m], row, m, act_table, nc, pos_keys, pos_rows, pos_bits,
                    pos_values, has_pos, pos_in_cost,
                )  # fmt: skip
            else:  # turn on the spot by one heading bin
                nc = c
                nhd = (h + (1 if m == 26 else nh - 1)) % nh
                cost, extra = step_cost(
                    gcur + turn_cost, -1, 0, act_table, nc, pos_keys, pos_rows, pos_bits,
                    pos_values, has_pos, False,
                )  # fmt: skip
            if not (_known_mask(nc, occ, plane, nz, fp, bstate, bmask, base) >> nhd) & 1:
                continue  # the body does not fit there at that heading
            if use_field:
                st = _GROW if bstate[nc] & _LOW else FOUND  # not closed backwards yet
                while st == _GROW:
                    st, bsize, bexp = _resume(
                        nc, trav, occ, shape, fp, offsets, actions, lengths, mult, bg, bstate,
                        bmask, base, bheap, bsize, bexp, si, sj, sk, guide, cancel, poll,
                    )  # fmt: skip
                    if st == _GROW:
                        bheap = _grow(bheap, 3 * bsize)
                if st == CANCELLED:
                    return CANCELLED, -1, expansions, keys, g, parent, bits, bexp, bheap
                if st == NO_PATH:
                    continue  # the goal is out of the body's reach from there
                hv = bg[nc]
            else:
                ni = nc // plane
                nj = (nc - ni * plane) // nz
                hv = _octile(
                    float(gi - ni), float(gj - nj), float(gk - (nc - ni * plane - nj * nz))
                )
            s, new = _find_or_add(keys, bits, nc * nh + nhd)
            if new:
                count += 1
            elif cost >= g[s] - (1e-9 if slot[s] == 0 else 0.0):
                continue
            g[s] = cost
            parent[s] = key
            p = slot[s]
            if new or p == 0:  # new, or closed and reopened
                i = size
                size += 1
            else:
                i = p - 1
            heap[3 * i] = cost + weight * hv + (0.0 if pos_in_cost else extra)
            heap[3 * i + 1] = cost
            heap[3 * i + 2] = s
            _sift_up(i, heap, slot, 0)
    return NO_PATH, -1, expansions, keys, g, parent, bits, bexp, bheap


@nb.njit(cache=True, nogil=True)
def _row(keys, bits, key):
    mask = len(keys) - 1
    s = _hash_slot(key, bits)
    while keys[s] != key:
        s = (s + 1) & mask
    return s


@nb.njit(cache=True, nogil=True)
def trace(keys, parent, bits, end):
    """Node keys from a start node to `end`, start first."""
    n = 0
    v = end
    while v != -1:
        n += 1
        v = parent[_row(keys, bits, v)]
    out = np.empty(n, np.int64)
    v = end
    for i in range(n - 1, -1, -1):
        out[i] = v
        v = parent[_row(keys, bits, v)]
    return out
