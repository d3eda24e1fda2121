"""Where a foot can land: exact downward ray casts against the scene's triangles.

The voxel map is coarse (one voxel of error on every surface); footholds use the real mesh so
that stance feet stand on the real step tops, and a foot over a gap finds no surface at all.
"""

from __future__ import annotations

import numpy as np
import trimesh


class SurfaceQuery:
    """Finds the first surface straight below points (embree via trimesh when available)."""

    def __init__(self, mesh: trimesh.Trimesh) -> None:
        self._mesh = mesh
        self._normals = np.asarray(mesh.face_normals, dtype=float)
        self._v0 = np.asarray(mesh.triangles[:, 0, :], dtype=float)
        self._ray = mesh.ray

    def height_below(self, points: np.ndarray, max_drop: float) -> np.ndarray:
        """z of the first surface under each point (N, 3), or NaN when none lies within max_drop.

        Only upward-facing triangles count as something a foot can stand on.
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        down = np.zeros_like(pts)
        down[:, 2] = -1.0
        out = np.full(len(pts), np.nan)
        tri = self._ray.intersects_first(pts, down)
        hit = tri >= 0
        if not np.any(hit):
            return out
        t = tri[hit]
        n = self._normals[t]
        # Ray p + s * (0, 0, -1) meets plane n·(x - v0) = 0 at s = n·(p - v0) / n_z.
        nz = n[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.einsum("ij,ij->i", n, pts[hit] - self._v0[t]) / nz
        z = pts[hit, 2] - s
        ok = (nz > 0.5) & (s >= -1e-9) & (s <= max_drop)
        vals = np.where(ok, z, np.nan)
        out[np.flatnonzero(hit)] = vals
        return out
