"""The body's footprint per heading: which columns around a trunk cell the body covers, and
over which height band, for each of a fixed set of headings.

The standable map checks an isotropic disk of the body's half-width, so it cannot tell a
0.65 m long body turning in a 0.5 m wide corridor from one walking along it. A heading-aware
search (`planning.heading_astar`) asks instead, for a trunk cell and a heading, whether every
column the rotated body covers is free over its band. Two rectangles in the trunk frame make
the body: the stance rectangle (the nominal feet, as wide as the standing robot) is checked
over the swing band, from `rise` above the supporting surface (what a foot steps onto) to the
trunk's clearance; the trunk box over the trunk's own height band only (a head may pass over
a low step a foot could not stand beside). The masks are precomputed once per robot and voxel
size, as Nav2's Smac planners precompute a footprint per heading bin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hyperguider.errors import PlanningError
from hyperguider.mapping.grid import GridSpec
from hyperguider.mapping.standable import Standability, rise_cells, vertical_reach

HEADINGS = 16
"""Heading bins over a full turn (22.5° each), heading h has yaw 2πh / HEADINGS."""

STANCE = 0
"""Mask entry kind: checked over the swing band (rise above the support .. clearance)."""
TRUNK = 1
"""Mask entry kind: checked over the trunk's band (trunk bottom .. clearance)."""


@dataclass(frozen=True)
class BodyShape:
    """The body in the trunk frame (metres): two axis-aligned rectangles and the trunk band."""

    stance: tuple[float, float, float, float]
    """(x_lo, x_hi, y_lo, y_hi) of the stance: the nominal feet, as wide as the robot stands."""
    trunk: tuple[float, float, float, float]
    """(x_lo, x_hi, y_lo, y_hi) of the trunk's bounding box."""
    trunk_bottom: float
    """z of the trunk's bottom relative to the trunk centre (negative: below it)."""

    def __post_init__(self) -> None:
        for name, r in (("stance", self.stance), ("trunk", self.trunk)):
            if len(r) != 4 or not all(math.isfinite(v) for v in r) or r[0] > r[1] or r[2] > r[3]:
                raise PlanningError(f"{name} must be (x_lo, x_hi, y_lo, y_hi), got {r!r}")
        if not math.isfinite(self.trunk_bottom) or self.trunk_bottom > 0:
            raise PlanningError(
                f"trunk_bottom must be a finite number <= 0, got {self.trunk_bottom}"
            )

    @property
    def half_length(self) -> float:
        """Largest distance of the body from the trunk centre along its x axis."""
        return max(abs(self.stance[0]), abs(self.stance[1]), abs(self.trunk[0]), abs(self.trunk[1]))


def body_shape(robot) -> BodyShape:
    """The BodyShape of a loaded `Quadruped`: feet from its nominal stance (x widened by the
    foot's own size, taken as the part of the standing half-width outside the feet), the width
    its standing body really has, and its trunk box."""
    feet = np.asarray(robot.nominal_feet_in_trunk, dtype=float)
    half_w = float(robot.body_half_width)
    foot_r = max(half_w - float(np.abs(feet[:, 1]).max()), 0.0)
    stance = (float(feet[:, 0].min()) - foot_r, float(feet[:, 0].max()) + foot_r, -half_w, half_w)
    c = np.asarray(robot.trunk_center, dtype=float)
    e = np.asarray(robot.trunk_half_extents, dtype=float)
    trunk = (float(c[0] - e[0]), float(c[0] + e[0]), float(c[1] - e[1]), float(c[1] + e[1]))
    return BodyShape(stance, trunk, min(float(robot.trunk_bottom), 0.0))


def _rect_cells(rect, yaw: float, h: float) -> set[tuple[int, int]]:
    """Grid offsets (di, dj) whose h-sized square overlaps (with positive area) the trunk-frame
    rectangle `rect` rotated by `yaw` about the trunk cell's centre (separating axis test)."""
    x_lo, x_hi, y_lo, y_hi = rect
    c, s = math.cos(yaw), math.sin(yaw)
    corners = np.array([[x_lo, y_lo], [x_hi, y_lo], [x_hi, y_hi], [x_lo, y_hi]])
    world = corners @ np.array([[c, s], [-s, c]])
    reach = int(math.ceil(np.abs(world).max() / h + 0.5)) + 1
    d = np.arange(-reach, reach + 1)
    di, dj = (a.ravel() for a in np.meshgrid(d, d, indexing="ij"))
    centres = np.stack([di, dj], axis=1) * h
    square = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * (h / 2)
    pts = centres[:, None, :] + square[None]  # (n, 4, 2)
    ok = np.ones(len(di), dtype=bool)
    eps = 1e-9 * h
    for axis in (np.array([1.0, 0.0]), np.array([0.0, 1.0]), np.array([c, s]), np.array([-s, c])):
        sp = pts @ axis
        rp = world @ axis
        ok &= (sp.max(axis=1) > rp.min() + eps) & (sp.min(axis=1) < rp.max() - eps)
    return {(int(a), int(b)) for a, b in zip(di[ok], dj[ok], strict=True)}


@dataclass(frozen=True)
class HeadingFootprints:
    """Per-heading footprint masks on one grid: `offsets[start[h]:start[h + 1]]` are heading
    h's (di, dj, kind) entries, kind STANCE or TRUNK."""

    offsets: np.ndarray
    """(M, 3) int64 rows (di, dj, kind) over all headings, heading by heading."""
    start: np.ndarray
    """(HEADINGS + 1,) int64 row ranges into `offsets`."""
    trunk_lo: int
    """Cells from the trunk cell down to the lowest layer a TRUNK entry checks (>= 0)."""
    rise_n: int
    """Layers above the supporting voxel a STANCE entry leaves unchecked (the standable map's)."""
    above_n: int
    """Free layers needed above the trunk cell (the standable map's clearance)."""
    shape: BodyShape
    voxel_size: float

    @property
    def headings(self) -> int:
        return len(self.start) - 1

    def cells(self, heading: int) -> np.ndarray:
        """(n, 3) (di, dj, kind) entries of one heading."""
        h = int(heading) % self.headings
        return self.offsets[self.start[h] : self.start[h + 1]]

    def yaw(self, heading) -> np.ndarray:
        """Yaw (rad, in (-π, π]) of heading bins."""
        a = np.asarray(heading, dtype=float) * (2 * math.pi / self.headings)
        return np.arctan2(np.sin(a), np.cos(a))


def heading_footprints(
    shape: BodyShape, spec: GridSpec, params: Standability, headings: int = HEADINGS
) -> HeadingFootprints:
    """The masks of `shape` for `headings` equally spaced headings on `spec`'s voxels, with
    the height bands of `params` (the standable map's rise and clearance)."""
    if not (isinstance(headings, int) and headings >= 4 and headings % 4 == 0):
        raise PlanningError(f"headings must be a positive multiple of 4, got {headings!r}")
    h = float(spec.voxel_size)
    rows, start = [], [0]
    for b in range(headings):
        yaw = 2 * math.pi * b / headings
        stance = _rect_cells(shape.stance, yaw, h)
        trunk = _rect_cells(shape.trunk, yaw, h) - stance
        part = [(i, j, STANCE) for i, j in sorted(stance)] + [
            (i, j, TRUNK) for i, j in sorted(trunk)
        ]
        rows.extend(part)
        start.append(start[-1] + len(part))
    offsets = np.array(rows, dtype=np.int64).reshape(-1, 3)
    trunk_lo = max(int(math.floor(-shape.trunk_bottom / h + 0.5)), 0)
    _, above_n = vertical_reach(spec, params)
    return HeadingFootprints(
        offsets, np.array(start, np.int64), trunk_lo, rise_cells(spec, params), above_n, shape, h
    )


__all__ = ["HEADINGS", "BodyShape", "HeadingFootprints", "body_shape", "heading_footprints"]
