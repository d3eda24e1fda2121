"""Render cameras: the named views of `hyperguider render --view` (iso, top, side, follow) and
an explicit camera, as (position, look_at) pairs and the OpenCV-convention orientation that
viser's `get_render` takes, so a shot never depends on a browser's camera round trip."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import HyperGuiderError

VIEWS = ("iso", "top", "side", "follow")
"""The named render views."""

TOP_FOV = math.radians(30.0)
"""The top view's field of view: narrow, from high up, so walls barely lean (near a plan)."""


class ViewError(HyperGuiderError):
    """A render view or camera that cannot be used (unknown name, degenerate pose)."""


@dataclass(frozen=True)
class Shot:
    """Where a render looks from: position, target and vertical field of view (radians)."""

    position: np.ndarray
    look_at: np.ndarray
    fov: float
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """World direction that is up in the image (the top view uses +y)."""

    def wxyz(self) -> np.ndarray:
        """Camera orientation in viser's (OpenCV) frame: +z forward, +x right, +y down."""
        return look_at_wxyz(self.position, self.look_at, self.up)


def look_at_wxyz(position, look_at, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Quaternion (w, x, y, z) of a camera at `position` looking at `look_at` with `up` up."""
    import viser.transforms as vtf

    p, t = np.asarray(position, float), np.asarray(look_at, float)
    forward = t - p
    n = float(np.linalg.norm(forward))
    if not np.all(np.isfinite(forward)) or n < 1e-9:
        raise ViewError(f"camera {p.tolist()} and look-at {t.tolist()} must differ")
    forward /= n
    right = np.cross(forward, np.asarray(up, float))
    if np.linalg.norm(right) < 1e-6:  # looking along `up`: pick any horizontal right
        right = np.cross(forward, (0.0, 1.0, 0.0))
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return vtf.SO3.from_matrix(np.column_stack([right, down, forward])).wxyz


def _fit_distance(half_w: float, half_h: float, fov: float, aspect: float) -> float:
    """Distance at which a (2·half_w × 2·half_h) rectangle fills a camera of vertical `fov`."""
    tan_v = math.tan(fov / 2)
    return max(half_h / tan_v, half_w / (tan_v * aspect), 0.1)


def view_shot(
    view: str,
    scene,
    *,
    fov: float,
    aspect: float,
    cut_above: float | None = None,
    trunk: tuple[np.ndarray, float] | None = None,
) -> Shot:
    """The camera of a named view for `scene` (bounds, start and goal).

    iso: the app's default camera; top: straight down over the whole scene (below the cut
    when there is one, so a cut-away building reads as a floor plan); side: level, from the
    side of the start-to-goal line; follow: behind and above `trunk` = (position, yaw), the
    robot as shown."""
    from ._export import default_camera

    if view not in VIEWS:
        raise ViewError(f"unknown view {view!r}; choose one of {', '.join(VIEWS)}")
    lo, hi = scene.bounds()
    if cut_above is not None:
        hi = hi.copy()
        hi[2] = min(hi[2], max(float(cut_above), lo[2]))
    centre = (lo + hi) / 2
    if view == "iso":
        pos, look = default_camera(scene, fov)
        return Shot(np.asarray(pos, float), np.asarray(look, float), fov)
    if view == "top":
        half = (hi - lo) / 2 * 1.05
        d = _fit_distance(half[0], half[1], TOP_FOV, aspect)
        look = np.array([centre[0], centre[1], lo[2]])
        return Shot(np.array([centre[0], centre[1], hi[2] + d]), look, TOP_FOV, (0.0, 1.0, 0.0))
    if view == "side":
        start, goal = np.asarray(scene.start.position), np.asarray(scene.goal.position)
        along = goal[:2] - start[:2]
        n = float(np.linalg.norm(along))
        along = along / n if n > 1e-6 else np.array([1.0, 0.0])
        side = np.array([-along[1], along[0], 0.0])
        ext = hi - lo
        width = abs(float(np.dot(ext[:2], along))) + abs(float(np.dot(ext[:2], side[:2])))
        d = _fit_distance(width / 2 * 1.05, ext[2] / 2 * 1.1, fov, aspect)
        # A little from above, so floors are seen as floors.
        return Shot(centre - side * d + np.array([0.0, 0.0, 0.15 * d]), centre, fov)
    if trunk is None:
        raise ViewError("the follow view needs a planned path (nothing to follow yet)")
    p, yaw = np.asarray(trunk[0], float), float(trunk[1])
    heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    return Shot(p - 1.4 * heading + np.array([0.0, 0.0, 0.9]), p + 0.6 * heading, fov)


def parse_point(text: str, what: str) -> tuple[float, float, float]:
    """'X,Y,Z' → three finite floats, or ViewError naming `what`."""
    try:
        v = tuple(float(t) for t in str(text).split(","))
    except ValueError:
        v = ()
    if len(v) != 3 or not all(math.isfinite(c) for c in v):
        raise ViewError(f"{what} must be X,Y,Z (three numbers, metres), got {text!r}")
    return v  # type: ignore[return-value]


__all__ = ["TOP_FOV", "VIEWS", "Shot", "ViewError", "look_at_wxyz", "parse_point", "view_shot"]
