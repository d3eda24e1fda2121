"""The numba kernel of `heading_astar`: A* over (cell, heading) nodes, with a body-aware
position-only cost-to-go as its heuristic.

Node key = flat cell index * H + heading. The grid may hold 10^8 cells and 16 headings, so
nothing is per node: the nodes a search reaches live in an open-addressing hash table (keys,
g, parent key, heap slot), grown by the caller's loop (`search`) when half full. The heap is
`_astar_kernel`'s interleaved (f, g, table row) heap with its sift functions, on the table's
slot array with base 0 (slot + 1 while open, 0 once closed).

The heuristic is the exact cost-to-go of a relaxed, position-only graph whose nodes are
(cell, run): a run is a maximal arc of consecutive headings at which the body fits in the cell
(`_mask_kernel`), within which it could turn on the spot. A move joins (p, run P) to
(c, run C) where P and C share a heading, at the cheapest shared heading's cost. Every
heading-aware move keeps its heading and every turn stays within its run, so the relaxed
distance is admissible and consistent, and it knows the passages the body fits at no heading
or cannot carry a heading through (a dog-leg whose arms share no turnable run), where the
plain position-only distance lets the search flood every heading of every cell nearer than
the detour. It is computed lazily, as in reverse resumable A* (Silver 2005): a search from
the goal towards the start, over a hash table like the forward one, resumed whenever the
forward search reaches a node it has not closed. On large guided grids (`corridor`) it runs
once, to the start, and the forward search keeps to the nodes it reached.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._astar_kernel import (
    CANCELLED,
    FOUND,
    NO_PATH,
    PARTIAL,
    _grow,
    _guided,
    _hash_find,
    _hash_slot,
    _octile,
    _sift_up,
    heap_pop,
    in_grid,
    step_cost,
)
from ._mask_kernel import add_runs, fits, known_mask, run_of, run_row

__all__ = ["CANCELLED", "FOUND", "NO_PATH", "PARTIAL", "fits", "search", "trace"]


@nb.njit(cache=True, nogil=True, inline="always")
def _edge(m, a, mult):
    """Relaxed cost of move `a` keeping one of the headings `m`: the cheapest of them."""
    best = np.inf
    for h in range(mult.shape[0]):
        if (m >> h) & 1 and mult[h, a] < best:
            best = mult[h, a]
    return best


@nb.njit(cache=True, nogil=True)
def _resume(target, trav, occ, shape, fp, offsets, actions, mult, lo, bstate, bmask, base, back,
            si, sj, sk, guide, back_weight, pos, cancel, poll):  # fmt: skip
    """Run the backward search until node `target` (cell * H + first bin of its run) is
    closed. `lo`: each move's cost at its cheapest heading (where both runs are full).
    `back` = (keys, g, slot, heap, size, count, expansions): rows of (cell, run) nodes, a
    cell's runs in consecutive rows found through its `bstate` word (`run_row`; g = inf
    where not reached yet), and a heap as the forward search's. Returns (status, back):
    FOUND (closed), NO_PATH (the heap ran dry first) or CANCELLED. Predecessors are relaxed:
    the cells p from which a move a leads into the expanded cell, each run of p's mask that
    shares a heading with the expanded run."""
    keys, g, slot, heap, size, count, bexp = back
    nx = shape[0]
    ny = shape[1]
    nz = shape[2]
    plane = ny * nz
    nh = mult.shape[0]
    tc = target // nh
    tfirst = target - tc * nh
    gtab, gnext, gdims, gfac, use_guide = guide
    full = (1 << nh) - 1
    while True:
        r = run_row(tc, tfirst, bmask[tc], nh, bstate)
        if r >= 0 and slot[r] == 0 and g[r] < np.inf:
            status = FOUND
            break
        if size == 0:
            status = NO_PATH
            break
        if bexp % poll == 0 and cancel[0] != 0:
            status = CANCELLED
            break
        if count + 26 * nh > len(keys):
            keys, g, slot = _grow(keys, count), _grow(g, count), _grow(slot, count)
        if 3 * (size + 26 * nh) > len(heap):
            heap = _grow(heap, 3 * size)
        row, size = heap_pop(heap, size, slot, 0)
        bexp += 1
        cur = keys[row] // nh
        run = run_of(bmask[cur], keys[row] - cur * nh, nh)[1]
        ci = cur // plane
        cj = (cur - ci * plane) // nz
        ck = cur - ci * plane - cj * nz
        gcur = g[row]
        if pos[4]:  # positional weights in the move costs: entering cur costs its weight
            w = _hash_find(pos[0], pos[1], pos[2], cur)
            if w >= 0:
                gcur += pos[3][w]
        for a in range(26):  # p = cur - actions[a]
            pi = ci - actions[a, 0]
            pj = cj - actions[a, 1]
            pk = ck - actions[a, 2]
            if not (0 <= pi < nx and 0 <= pj < ny and 0 <= pk < nz):
                continue
            p = cur - offsets[a]
            if not trav[p]:
                continue
            pm = known_mask(p, occ, plane, nz, fp, bstate, bmask, base)
            left = pm & run
            while left:  # each run of p's mask that shares a heading with `run`
                if pm == full:  # the open: one run from bin 0, no bit scan
                    first, prun = 0, full
                else:
                    h0 = 0
                    while not (left >> h0) & 1:
                        h0 += 1
                    first, prun = run_of(pm, h0, nh)
                left &= ~prun
                both = prun & run
                cost = gcur + (lo[a] if both == full else _edge(both, a, mult))
                q = run_row(p, first, pm, nh, bstate)
                if q < 0:  # p's first visit: rows for each of its runs
                    q = count
                    count = add_runs(p, pm, nh, bstate, base, count)
                    for x in range(q, count):
                        g[x] = np.inf
                    q = run_row(p, first, pm, nh, bstate)
                new = g[q] == np.inf
                if new:
                    keys[q] = p * nh + first
                elif slot[q] == 0 or cost >= g[q]:
                    continue  # closed: exact (consistent order) or guided (never reopened)
                h = _octile(float(si - pi), float(sj - pj), float(sk - pk))
                if use_guide:
                    h = back_weight * max(h, _guided(gtab, gnext, gdims, gfac, pi, pj, pk))
                g[q] = cost
                if new:
                    i = size
                    size += 1
                else:
                    i = slot[q] - 1
                heap[3 * i] = cost + h
                heap[3 * i + 1] = cost
                heap[3 * i + 2] = q
                _sift_up(i, heap, slot, 0)
    return status, (keys, g, slot, heap, size, count, bexp)


@nb.njit(cache=True, nogil=True, inline="always")
def _probe(keys, bits, key, add):
    """(row of `key` in the table, whether it was added now): with `add` an absent key is
    inserted, else its row is -1."""
    mask = len(keys) - 1
    s = _hash_slot(key, bits)
    while True:
        k = keys[s]
        if k == key:
            return s, False
        if k == -1:
            if not add:
                return -1, False
            keys[s] = key
            return s, True
        s = (s + 1) & mask


@nb.njit(cache=True, nogil=True)
def _row_or(keys, bits, key):
    """Row of `key` in the table, -1 when absent."""
    return _probe(keys, bits, key, False)[0]


@nb.njit(cache=True, nogil=True)
def _find_or_add(keys, bits, key):
    """Row of `key` in the table and whether it was added now."""
    return _probe(keys, bits, key, True)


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
def _room(keys, g, parent, slot, heap, size, count):
    """The table twice as large (`_rehash`) and the heap doubled: room for the next expansion
    of either search. Both grow when either is nearly full: one path, amortised O(1), at most
    twice the memory."""
    keys, g, parent, slot, bits = _rehash(keys, g, parent, slot, heap, size)
    return keys, g, parent, slot, bits, _grow(heap, 3 * size)


@nb.njit(cache=True, nogil=True)
def search(
    trav, occ, shape, fp, starts, goal, offsets, actions, mult, turn_cost,
    bstate, bmask, bgen, use_field, weight, guide, back_weight, corridor,
    pos_keys, pos_rows, pos_bits, pos_values, has_pos, pos_in_cost,
    act_keys, act_rows, act_bits, act_table, has_act,
    max_expansions, cancel, poll, capacity,
):  # fmt: skip
    """A* from the start nodes `starts` (node keys, cost 0) to any heading of cell `goal`.
    `fp` = (column words per heading, union columns, scratch, rise_n, above_n, trunk_lo,
    start cell, start heading bits) of the footprint (`_mask_kernel._mask`): a node is
    generated only where its heading is in its cell's mask (the start cell's mask includes
    the start bits: the robot stands there as it is). `use_field`: the relaxed cost-to-go
    heuristic (module docstring), else the octile
    distance. `corridor` (large guided grids): the backward search runs once, to the start,
    and the forward one keeps to the nodes it reached, open ones at their (upper bound) g.
    Returns (status, end key, expansions, table keys, g, parent keys, table bits, backward
    expansions)."""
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
    pos = (pos_keys, pos_rows, pos_bits, pos_values, has_pos and pos_in_cost)
    lo = np.empty(26)  # each move's cheapest heading: its relaxed cost where all headings fit
    for a in range(26):
        lo[a] = _edge((1 << nh) - 1, a, mult)
    bkeys = np.empty(capacity, np.int64)
    bg = np.empty(capacity, np.float64)
    bslot = np.zeros(capacity, np.int64)
    bheap = np.empty(3 * 4096, np.float64)
    bsize = 0
    gm = known_mask(goal, occ, plane, nz, fp, bstate, bmask, base)
    left = gm if use_field else 0
    bcount = add_runs(goal, gm, nh, bstate, base, 0) if left else 0
    for x in range(bcount):
        bg[x] = np.inf
    while left:  # the backward search starts at every run of the goal's mask
        h0 = 0
        while not (left >> h0) & 1:
            h0 += 1
        first, run = run_of(gm, h0, nh)
        left &= ~run
        q = run_row(goal, first, gm, nh, bstate)
        bkeys[q] = goal * nh + first
        bg[q] = 0.0
        bheap[3 * bsize] = _octile(float(si - gi), float(sj - gj), float(sk - gk))
        bheap[3 * bsize + 1] = 0.0
        bheap[3 * bsize + 2] = q
        bsize += 1
        _sift_up(bsize - 1, bheap, bslot, 0)
    back = (bkeys, bg, bslot, bheap, bsize, bcount, np.int64(0))  # int64: one _resume build
    sm = known_mask(s_flat, occ, plane, nz, fp, bstate, bmask, base)
    for n in range(len(starts) if corridor else 0):  # once to the start, then no more
        h0 = starts[n] - s_flat * nh
        if (sm >> h0) & 1:
            st, back = _resume(
                s_flat * nh + run_of(sm, h0, nh)[0], trav, occ, shape, fp, offsets, actions,
                mult, lo, bstate, bmask, base, back, si, sj, sk, guide, back_weight, pos,
                cancel, poll,
            )  # fmt: skip
            if st == CANCELLED:
                return CANCELLED, -1, 0, np.full(1, -1, np.int64), bg, bkeys, 1, back[6]
    bg, bslot = back[1], back[2]  # (the hot loop's locals)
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
    mask = known_mask(s_flat, occ, plane, nz, fp, bstate, bmask, base)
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
        if 2 * (count + 28) > len(keys) or 3 * (size + 28) > len(heap):
            keys, g, parent, slot, bits, heap = _room(
                keys, g, parent, slot, heap, np.int64(size), np.int64(count)
            )  # int64, not the literal 0 typing sees first: one build of _room, not two
        if expansions % poll == 0 and cancel[0] != 0:
            return CANCELLED, -1, expansions, keys, g, parent, bits, back[6]
        if expansions >= max_expansions:
            return PARTIAL, best, expansions, keys, g, parent, bits, back[6]
        r, size = heap_pop(heap, size, slot, 0)
        key = keys[r]
        c = key // nh
        h = key - c * nh
        ci = c // plane
        cj = (c - ci * plane) // nz
        ck = c - ci * plane - cj * nz
        expansions += 1
        if c == goal:
            return FOUND, key, expansions, keys, g, parent, bits, back[6]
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
            mask = known_mask(nc, occ, plane, nz, fp, bstate, bmask, base)
            if not (mask >> nhd) & 1:
                continue  # the body does not fit there at that heading
            if use_field:
                first = run_of(mask, nhd, nh)[0]
                r = run_row(nc, first, mask, nh, bstate)
                if corridor:  # the backward search's cells only, open ones at their g
                    if r < 0 or bg[r] == np.inf:
                        continue
                elif r < 0 or bg[r] == np.inf or bslot[r] != 0:  # not closed backwards yet
                    st, back = _resume(
                        nc * nh + first, trav, occ, shape, fp, offsets, actions, mult, lo, bstate,
                        bmask, base, back, si, sj, sk, guide, back_weight, pos, cancel,
                        poll,
                    )  # fmt: skip
                    if st == CANCELLED:
                        return CANCELLED, -1, expansions, keys, g, parent, bits, back[6]
                    if st == NO_PATH:
                        continue  # the goal is out of the body's reach from there
                    bg, bslot = back[1], back[2]
                    r = run_row(nc, first, mask, nh, bstate)
                hv = bg[r]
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
    return NO_PATH, -1, expansions, keys, g, parent, bits, back[6]


@nb.njit(cache=True, nogil=True)
def trace(keys, parent, bits, end):
    """Node keys from a start node to `end`, start first."""
    n = 0
    v = end
    while v != -1:
        n += 1
        v = parent[_row_or(keys, bits, v)]
    out = np.empty(n, np.int64)
    v = end
    for i in range(n - 1, -1, -1):
        out[i] = v
        v = parent[_row_or(keys, bits, v)]
    return out
