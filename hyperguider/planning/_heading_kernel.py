"""The numba kernel of `heading_astar`: A* over (cell, heading) nodes.

Node key = flat cell index * H + heading. The grid may hold 10^8 cells and 16 headings, so
nothing is per node: the nodes a search reaches live in an open-addressing hash table (keys,
g, parent key, heap slot), grown by the caller's loop (`search`) when half full. The heap is
`_astar_kernel`'s interleaved (f, g, table row) heap with its sift functions, on the table's
slot array with base 0 (slot + 1 while open, 0 once closed); -2 marks a node whose footprint
does not fit. A node's footprint is checked once, lazily, when it is first popped (most
generated nodes are never popped, and a check reads ~70 columns).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._astar_kernel import (
    CANCELLED,
    FOUND,
    NO_PATH,
    PARTIAL,
    _hash_find,
    _hash_slot,
    _octile,
    _sift_down,
    _sift_up,
)

__all__ = ["CANCELLED", "FOUND", "NO_PATH", "PARTIAL", "fits", "search", "trace"]

BLOCKED = -2
_GROW = -1


@nb.njit(cache=True, nogil=True)
def fits(occ, i, j, k, offs, lo_row, hi_row, rise_n, above_n, trunk_lo):
    """Whether the footprint rows offs[lo_row:hi_row] (di, dj, kind) around trunk cell
    (i, j, k) are free of occupied voxels over their bands (see `mapping.footprint`); columns
    outside the grid count as free, as in the standable map."""
    nx, ny, nz = occ.shape
    below = -1
    for z in range(k - 1, -1, -1):
        if occ[i, j, z]:
            below = z
            break
    hi = min(k + above_n, nz - 1)
    lo_s = min(below + 1 + rise_n, k)
    lo_t = max(k - trunk_lo, 0)
    for r in range(lo_row, hi_row):
        a = i + offs[r, 0]
        b = j + offs[r, 1]
        if a < 0 or a >= nx or b < 0 or b >= ny:
            continue
        lo = lo_s if offs[r, 2] == 0 else lo_t
        for z in range(lo, hi + 1):
            if occ[a, b, z]:
                return False
    return True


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
def _rehash(keys, g, parent, slot, fit, heap, size):
    """The table at twice the size; the heap's rows are renumbered (in place)."""
    n = 2 * len(keys)
    bits = 1
    while (1 << bits) < n:
        bits += 1
    nk = np.full(n, -1, np.int64)
    ng = np.empty(n, np.float64)
    npar = np.empty(n, np.int64)
    nslot = np.zeros(n, np.int64)
    nfit = np.zeros(n, np.int8)
    where = np.full(len(keys), -1, np.int64)
    for r in range(len(keys)):
        if keys[r] != -1:
            s, _ = _find_or_add(nk, bits, keys[r])
            ng[s] = g[r]
            npar[s] = parent[r]
            nslot[s] = slot[r]
            nfit[s] = fit[r]
            where[r] = s
    for i in range(size):
        heap[3 * i + 2] = where[int(heap[3 * i + 2])]
    return nk, ng, npar, nslot, nfit, bits


@nb.njit(cache=True, nogil=True, inline="always")
def _decode(key, nh, plane, nz):
    """(flat cell, heading, i, j, k) of a node key."""
    c = key // nh
    h = key - c * nh
    ci = c // plane
    cj = (c - ci * plane) // nz
    return c, h, ci, cj, c - ci * plane - cj * nz


@nb.njit(cache=True, nogil=True)
def _heuristic(c, gi, gj, gk, plane, nz, bg, bstate, bgen, use_field):
    """Distance to the goal from cell c: the backward search's exact g where it closed c,
    else the octile distance (both lower bounds of the position-only distance)."""
    if use_field:
        v = bstate[c]
        if (v >> 32) == bgen and (v & 0xFFFFFFFF) == 0:
            return bg[c]
    ci = c // plane
    cj = (c - ci * plane) // nz
    ck = c - ci * plane - cj * nz
    return _octile(float(gi - ci), float(gj - cj), float(gk - ck))


@nb.njit(cache=True, nogil=True)
def search(
    trav, occ, shape, nh, offs, hstart, rise_n, above_n, trunk_lo,
    starts, start_checked, goal, offsets, actions, mult, turn_cost,
    bg, bstate, bgen, use_field, weight,
    pos_keys, pos_rows, pos_bits, pos_values, has_pos, pos_in_cost,
    act_keys, act_rows, act_bits, act_table, has_act,
    max_expansions, cancel, poll, capacity,
):  # fmt: skip
    """A* from the start nodes `starts` (node keys, cost 0; their footprints are checked when
    `start_checked`) to any heading of cell `goal`. Returns (status, end key, expansions,
    table keys, g, parent keys, table bits): trace the path with `trace`."""
    nx = shape[0]
    ny = shape[1]
    nz = shape[2]
    plane = ny * nz
    gi = goal // plane
    gj = (goal - gi * plane) // nz
    gk = goal - gi * plane - gj * nz
    bits = 1
    while (1 << bits) < capacity:
        bits += 1
    keys = np.full(1 << bits, -1, np.int64)
    g = np.empty(1 << bits, np.float64)
    parent = np.empty(1 << bits, np.int64)
    slot = np.zeros(1 << bits, np.int64)
    fit = np.zeros(1 << bits, np.int8)  # 0 unchecked, 1 fits
    heap = np.empty(3 * 4096, np.float64)
    count = 0
    size = 0
    best = -1
    best_d2 = 1 << 62
    for s in range(len(starts)):
        key = starts[s]
        c, h, ci, cj, ck = _decode(key, nh, plane, nz)
        r, _ = _find_or_add(keys, bits, key)
        count += 1
        fit[r] = 0 if start_checked else 1
        g[r] = 0.0
        parent[r] = -1
        f = weight * _heuristic(c, gi, gj, gk, plane, nz, bg, bstate, bgen, use_field)
        if has_pos and not pos_in_cost:
            q = _hash_find(pos_keys, pos_rows, pos_bits, c)
            if q >= 0:
                f += pos_values[q]
        heap[3 * size] = f
        heap[3 * size + 1] = 0.0
        heap[3 * size + 2] = r
        size += 1
        _sift_up(size - 1, heap, slot, 0)
        d2 = (gi - ci) ** 2 + (gj - cj) ** 2 + (gk - ck) ** 2
        if d2 < best_d2:
            best_d2 = d2
            best = key
    expansions = 0
    while size > 0:
        if 2 * (count + 28) > len(keys):
            keys, g, parent, slot, fit, bits = _rehash(keys, g, parent, slot, fit, heap, size)
        if 3 * (size + 28) > len(heap):
            big = np.empty(2 * len(heap), np.float64)
            for i in range(3 * size):
                big[i] = heap[i]
            heap = big
        if expansions % poll == 0 and cancel[0] != 0:
            return CANCELLED, -1, expansions, keys, g, parent, bits
        if expansions >= max_expansions:
            return PARTIAL, best, expansions, keys, g, parent, bits
        r = int(heap[2])
        size -= 1
        if size > 0:
            heap[0] = heap[3 * size]
            heap[1] = heap[3 * size + 1]
            heap[2] = heap[3 * size + 2]
            _sift_down(0, size, heap, slot, 0)
        slot[r] = 0
        key = keys[r]
        c, h, ci, cj, ck = _decode(key, nh, plane, nz)
        if fit[r] == 0:
            if not fits(
                occ, ci, cj, ck, offs, hstart[h], hstart[h + 1], rise_n, above_n, trunk_lo
            ):  # fmt: skip
                slot[r] = BLOCKED
                continue
            fit[r] = 1
        expansions += 1
        if c == goal:
            return FOUND, key, expansions, keys, g, parent, bits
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
                ni = ci + actions[m, 0]
                nj = cj + actions[m, 1]
                nk = ck + actions[m, 2]
                if not (0 <= ni < nx and 0 <= nj < ny and 0 <= nk < nz):
                    continue
                nc = c + offsets[m]
                if not trav[nc]:
                    continue
                nhd = h
                cost = gcur + mult[h, m]
                if row >= 0:
                    cost += act_table[row, m]
            else:  # turn on the spot by one heading bin
                nc = c
                nhd = (h + (1 if m == 26 else nh - 1)) % nh
                cost = gcur + turn_cost
            extra = 0.0
            if has_pos:
                q = _hash_find(pos_keys, pos_rows, pos_bits, nc)
                if q >= 0:
                    extra = pos_values[q]
            if pos_in_cost and m < 26:
                cost += extra
            nkey = nc * nh + nhd
            s, new = _find_or_add(keys, bits, nkey)
            if new:
                count += 1
            else:
                p = slot[s]
                if p == BLOCKED:
                    continue
                if cost >= g[s] - (1e-9 if p == 0 else 0.0):
                    continue
            hv = weight * _heuristic(nc, gi, gj, gk, plane, nz, bg, bstate, bgen, use_field)
            if not pos_in_cost:
                hv += extra
            g[s] = cost
            parent[s] = key
            p = slot[s]
            if new or p == 0:  # new, or closed and reopened
                i = size
                size += 1
            else:
                i = p - 1
            heap[3 * i] = cost + hv
            heap[3 * i + 1] = cost
            heap[3 * i + 2] = s
            _sift_up(i, heap, slot, 0)
    return NO_PATH, -1, expansions, keys, g, parent, bits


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

