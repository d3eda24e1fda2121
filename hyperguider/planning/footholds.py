"""Where a foot can land: exact vertical ray casts against the scene's triangles.

The voxel map is coarse (one voxel of error on every surface); footholds use the real mesh so
that stance feet stand on the real step tops, and a foot over a gap finds no surface at all.

Real meshes are messy: floors exported from SketchUp or Collada are often two coincident
triangles with opposite normals, some are single triangles facing down, and a ray meets
several layers (a table top above a floor). So a query looks at every triangle under the
point, treats each walkable triangle as double-sided, and returns the nearest surface below.
Every query is a vertical ray, so the triangles are bucketed once on an xy grid and a numba
kernel tests only the bucket under each point; no general ray tracer is needed.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
import trimesh

WALKABLE_NZ = 0.5
"""A triangle whose unit normal has |z| above this (slopes under 60°) can carry a foot."""


@nb.njit(cache=True, nogil=True)
def _fill_buckets(lo, hi, origin, cell, shape, counts_only, starts, out):
    n = 0
    for t in range(lo.shape[0]):
        i0 = max(int(math.floor((lo[t, 0] - origin[0]) / cell)), 0)
        j0 = max(int(math.floor((lo[t, 1] - origin[1]) / cell)), 0)
        i1 = min(int(math.floor((hi[t, 0] - origin[0]) / cell)), shape[0] - 1)
        j1 = min(int(math.floor((hi[t, 1] - origin[1]) / cell)), shape[1] - 1)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                b = i * shape[1] + j
                if counts_only:
                    starts[b + 1] += 1
                else:
                    out[starts[b]] = t
                    starts[b] += 1
                n += 1
    return n


@nb.njit(cache=True, nogil=True)
def _query(pts, max_drop, tri, origin, cell, shape, starts, ids, out_z, out_t):
    eps = 1e-9
    for k in range(pts.shape[0]):
        px, py, pz = pts[k, 0], pts[k, 1], pts[k, 2]
        out_z[k] = np.nan
        out_t[k] = -1
        i = int(math.floor((px - origin[0]) / cell))
        j = int(math.floor((py - origin[1]) / cell))
        if i < 0 or j < 0 or i >= shape[0] or j >= shape[1]:
            continue
        b = i * shape[1] + j
        best = -np.inf
        for m in range(starts[b], starts[b + 1]):
            t = ids[m]
            ax, ay = tri[t, 0, 0], tri[t, 0, 1]
            bx, by = tri[t, 1, 0], tri[t, 1, 1]
            cx, cy = tri[t, 2, 0], tri[t, 2, 1]
            det = (by - cy) * (ax - cx) + (cx - bx) * (ay - cy)
            if abs(det) < 1e-14:
                continue
            l1 = ((by - cy) * (px - cx) + (cx - bx) * (py - cy)) / det
            l2 = ((cy - ay) * (px - cx) + (ax - cx) * (py - cy)) / det
            l3 = 1.0 - l1 - l2
            tol = -1e-7
            if l1 < tol or l2 < tol or l3 < tol:
                continue
            z = l1 * tri[t, 0, 2] + l2 * tri[t, 1, 2] + l3 * tri[t, 2, 2]
            if z > pz + eps or z < pz - max_drop - eps:
                continue
            if z > best:
                best = z
                out_t[k] = t
        if out_t[k] >= 0:
            out_z[k] = best


class SurfaceQuery:
    """The nearest walkable surface straight below points, on any triangle soup."""

    def __init__(self, mesh: trimesh.Trimesh) -> None:
        tri = np.ascontiguousarray(mesh.triangles, dtype=np.float64).reshape(-1, 3, 3)
        normals = np.asarray(mesh.face_normals, dtype=np.float64).reshape(-1, 3)
        # Walls and other steep faces never carry a foot: leave them out of the buckets.
        keep = np.abs(normals[:, 2]) > WALKABLE_NZ
        self._tri = np.ascontiguousarray(tri[keep])
        lo = self._tri.min(axis=1) if len(self._tri) else np.zeros((0, 3))
        hi = self._tri.max(axis=1) if len(self._tri) else np.zeros((0, 3))
        if len(self._tri):
            span = hi[:, :2] - lo[:, :2]
            # Buckets about the size of a typical triangle, at least 5 cm, at most ~4M buckets.
            cell = max(float(np.median(span.max(axis=1))), 0.05)
            glo, ghi = lo[:, :2].min(axis=0), hi[:, :2].max(axis=0)
            area = float(np.prod(np.maximum(ghi - glo, cell)))
            cell = max(cell, math.sqrt(area / 4e6))
        else:
            cell, glo, ghi = 1.0, np.zeros(2), np.ones(2)
        self._cell = float(cell)
        self._origin = np.asarray(glo, dtype=np.float64)
        shape = np.maximum(np.ceil((ghi - glo) / cell).astype(np.int64) + 1, 1)
        self._shape = shape
        starts = np.zeros(int(shape[0] * shape[1]) + 1, dtype=np.int64)
        empty = np.zeros(0, dtype=np.int64)
        _fill_buckets(lo, hi, self._origin, self._cell, shape, True, starts, empty)
        starts = np.cumsum(starts)
        ids = np.empty(int(starts[-1]), dtype=np.int64)
        cursor = starts.copy()
        _fill_buckets(lo, hi, self._origin, self._cell, shape, False, cursor, ids)
        self._starts = starts
        self._ids = ids

    def height_below(self, points: np.ndarray, max_drop: float) -> np.ndarray:
        """z of the nearest walkable surface at or below each point (N, 3), NaN when none lies
        within max_drop. Both faces of a triangle count: coincident floor pairs with opposite
        normals and single downward-facing floor triangles are as walkable as clean ones."""
        pts = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=np.float64)))
        z = np.empty(len(pts))
        t = np.empty(len(pts), dtype=np.int64)
        _query(
            pts, float(max_drop), self._tri, self._origin, self._cell,
            self._shape, self._starts, self._ids, z, t,
        )  # fmt: skip
        return z
