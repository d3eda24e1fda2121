"""Ray queries on a scene's combined mesh for placing things (a new box in front of the
camera, on the ground): the front ends ask these instead of casting rays themselves."""

from __future__ import annotations

import numpy as np
import trimesh


def first_hit(mesh: trimesh.Trimesh, origin, direction) -> np.ndarray | None:
    """The nearest point where the ray from `origin` along `direction` meets `mesh`, or None
    (also for a zero direction)."""
    o = np.asarray(origin, dtype=float).reshape(3)
    d = np.asarray(direction, dtype=float).reshape(3)
    n = float(np.linalg.norm(d))
    if not (np.all(np.isfinite(o)) and np.isfinite(n) and n > 1e-9):
        return None
    hits, _, _ = mesh.ray.intersects_location([o], [d / n])
    if not len(hits):
        return None
    return hits[int(np.argmin(np.linalg.norm(hits - o, axis=1)))]


def top_below(mesh: trimesh.Trimesh, xy, top: float) -> float | None:
    """Height of the highest surface of `mesh` straight below (x, y, top), or None."""
    x, y = (float(v) for v in np.asarray(xy, dtype=float).reshape(-1)[:2])
    hits, _, _ = mesh.ray.intersects_location([[x, y, float(top)]], [[0.0, 0.0, -1.0]])
    return float(hits[:, 2].max()) if len(hits) else None


__all__ = ["first_hit", "top_below"]
