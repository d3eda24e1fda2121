"""Geometry checks that catch a wrong import before anyone plans on it: upside down, wrong
units, start or goal over no geometry. Plain passes over the triangles (no ray tracer to
build), so `load_scene` runs them on every load and `plan` / `serve` print the warnings.

The up-axis evidence, in order of trust:
- where the floor is: the height with the most upward-facing area (closed solids and
  double-sided floors have as much downward as upward area, but their floor's top still
  faces up); a right-way-up building rises above its floor and hangs little below it;
- the share of horizontal area facing up against down, which only single-sided exports
  (a floor drawn as one face) tell apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np
import trimesh

HORIZONTAL_NZ = 0.7
"""A face whose unit normal has |z| above this counts as horizontal (floor or ceiling)."""


@dataclass(frozen=True)
class UpEvidence:
    """How the geometry's faces point, in the world frame after import."""

    up_area: float
    """m² of faces facing up (nz > 0.7)."""
    down_area: float
    """m² of faces facing down (nz < -0.7)."""
    total_area: float
    """m² of all faces."""
    floor_z: float
    """Height of the most upward-facing area: where the floor is."""
    floor_area: float
    """m² of upward-facing area within a few cm of floor_z."""
    above: float
    """How far the geometry rises above the floor, m."""
    below: float
    """How far it hangs below the floor, m."""

    @property
    def up_share(self) -> float:
        """Upward-facing share of the horizontal area (0.5 for closed solids)."""
        horizontal = self.up_area + self.down_area
        return self.up_area / horizontal if horizontal > 0 else 0.5

    def upside_down(self) -> bool:
        """Whether the geometry looks upside down: it hangs well below its floor and rises
        little above it, or its horizontal faces mostly face down."""
        hangs = self.below > max(0.5, 2.0 * self.above)
        faces_down = self.down_area > 2.0 * self.up_area and self.down_area > 0.05 * self.total_area
        return hangs or faces_down


def up_evidence(meshes: list[trimesh.Trimesh], bin_size: float = 0.05) -> UpEvidence:
    """The up-axis evidence of world-frame meshes (taken together)."""
    normals = np.concatenate([np.asarray(m.face_normals) for m in meshes])
    areas = np.concatenate([np.asarray(m.area_faces) for m in meshes])
    zc = np.concatenate([np.asarray(m.triangles_center)[:, 2] for m in meshes])
    up = normals[:, 2] > HORIZONTAL_NZ
    down = normals[:, 2] < -HORIZONTAL_NZ
    bounds = np.array([m.bounds[:, 2] for m in meshes])
    lo, hi = float(bounds[:, 0].min()), float(bounds[:, 1].max())
    if up.any():
        bins = np.floor((zc[up] - lo) / bin_size).astype(np.int64)
        per = np.bincount(bins, weights=areas[up])
        best = int(np.argmax(per))
        mask = bins == best
        floor_z = float(np.average(zc[up][mask], weights=areas[up][mask]))
        floor_area = float(per[best])
    else:
        floor_z, floor_area = lo, 0.0
    return UpEvidence(
        float(areas[up].sum()),
        float(areas[down].sum()),
        float(areas.sum()),
        floor_z,
        floor_area,
        hi - floor_z,
        floor_z - lo,
    )


def columns_at(meshes: list[trimesh.Trimesh], xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each (x, y), the lowest and highest z where the meshes cross that vertical line
    (NaN where they do not)."""
    xy = np.ascontiguousarray(np.asarray(xy, dtype=float).reshape(-1, 2))
    out_lo = np.full(len(xy), np.inf)
    out_hi = np.full(len(xy), -np.inf)
    for m in meshes:
        _column_hits(
            np.ascontiguousarray(m.vertices, dtype=np.float64),
            np.ascontiguousarray(m.faces, dtype=np.int64),
            xy, out_lo, out_hi,
        )  # fmt: skip
    missed = ~np.isfinite(out_lo)
    out_lo[missed] = np.nan
    out_hi[missed] = np.nan
    return out_lo, out_hi


@nb.njit(cache=True, nogil=True)
def _column_hits(vertices, faces, xy, out_lo, out_hi):
    """Lower out_lo / raise out_hi to the z where each triangle crosses each vertical line
    (one pass over the triangles, no per-triangle arrays: 1M triangles in milliseconds)."""
    for t in range(faces.shape[0]):
        a = vertices[faces[t, 0]]
        b = vertices[faces[t, 1]]
        c = vertices[faces[t, 2]]
        xmin = min(a[0], b[0], c[0])
        xmax = max(a[0], b[0], c[0])
        ymin = min(a[1], b[1], c[1])
        ymax = max(a[1], b[1], c[1])
        for n in range(xy.shape[0]):
            x = xy[n, 0]
            y = xy[n, 1]
            if x < xmin or x > xmax or y < ymin or y > ymax:
                continue
            det = (b[1] - c[1]) * (a[0] - c[0]) + (c[0] - b[0]) * (a[1] - c[1])
            if abs(det) <= 1e-14:
                continue
            l1 = ((b[1] - c[1]) * (x - c[0]) + (c[0] - b[0]) * (y - c[1])) / det
            l2 = ((c[1] - a[1]) * (x - c[0]) + (a[0] - c[0]) * (y - c[1])) / det
            l3 = 1.0 - l1 - l2
            if l1 >= -1e-9 and l2 >= -1e-9 and l3 >= -1e-9:
                z = l1 * a[2] + l2 * b[2] + l3 * c[2]
                out_lo[n] = min(out_lo[n], z)
                out_hi[n] = max(out_hi[n], z)


def pose_warnings(meshes: list[trimesh.Trimesh], poses: dict[str, np.ndarray]) -> list[str]:
    """A warning for each named trunk position with no geometry under it: nothing at all in
    its column (outside the geometry) or only geometry above it (under all geometry)."""
    names = list(poses)
    xyz = np.array([poses[n] for n in names], dtype=float).reshape(-1, 3)
    lo, _ = columns_at(meshes, xyz[:, :2])
    out = []
    for name, p, low in zip(names, xyz, lo, strict=True):
        where = f"({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) m"
        if np.isnan(low):
            out.append(f"{name} at {where} is outside the geometry: nothing lies under it")
        elif low > p[2]:
            out.append(
                f"{name} at {where} is under all geometry (the lowest surface in its column is "
                f"at z {low:.2f} m): is the scene upside down, or the pose too low?"
            )
    return out


def upside_down_warning(ev: UpEvidence, hint: str = "") -> str | None:
    """The warning for geometry that looks upside down, or None."""
    if not ev.upside_down():
        return None
    return (
        f"the geometry looks upside down: the floor (most upward-facing area, "
        f"{ev.floor_area:.1f} m² at z {ev.floor_z:.2f} m) has {ev.below:.2f} m of geometry "
        f"below it and {ev.above:.2f} m above, and {100 * ev.up_share:.0f}% of the horizontal "
        f"area faces up{hint}"
    )


def up_axis_guess(mesh: trimesh.Trimesh, info: dict) -> list[tuple[str, bool, float]]:
    """Each up axis the entry could have used, best first: (axis, looks right way up, m² of
    floor found). The imported mesh is turned as if the entry had named that axis (about
    the world origin, assuming a uniform scale; the evidence does not depend on position)."""
    from hyperguider.scene._placement import up_axis_rotation

    roll, pitch, yaw = (math.radians(a) for a in info.get("rpy_deg", (0.0, 0.0, 0.0)))
    rpy = trimesh.transformations.euler_matrix(roll, pitch, yaw, "sxyz")
    current = up_axis_rotation(info["up_axis"])
    out = []
    for axis in ("z", "y", "x", "-z", "-y", "-x"):
        turn = rpy @ up_axis_rotation(axis) @ current.T @ rpy.T
        ev = up_evidence([mesh.copy().apply_transform(turn)])
        out.append((axis, not ev.upside_down(), ev.floor_area))
    return sorted(out, key=lambda c: (not c[1], -c[2]))


def units_guess(extent: float, declared_m: float | None = None) -> str:
    """A one-line guess at the units from the scene's largest extent (m after scale)."""
    if declared_m is not None and abs(declared_m - 1.0) > 1e-6:
        note = f"the file declares 1 unit = {declared_m:g} m (not applied: set scale)"
    else:
        note = ""
    if extent > 500:
        guess = f"largest extent {extent:.0f} m: probably mm or inches, not metres"
    elif extent > 150:
        guess = f'largest extent {extent:.0f} m: maybe inches or cm (scale = "in" / "cm")'
    elif extent < 0.5:
        guess = f"largest extent {extent:.2f} m: too small for a robot's world (km? ft?)"
    else:
        guess = f"largest extent {extent:.1f} m: plausible in metres"
    return f"{guess}; {note}" if note else guess


__all__ = [
    "UpEvidence",
    "columns_at",
    "pose_warnings",
    "units_guess",
    "up_axis_guess",
    "up_evidence",
    "upside_down_warning",
]
