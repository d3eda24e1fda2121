"""The operator's edits as one immutable value: what undo/redo, autosave and front ends share."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import SessionError
from ..mapping.obstacles import BoxObstacle
from ..pose import Pose

MAX_OBSTACLES = 5000
"""More boxes than this is refused: each one costs map updates and collision checks."""

MAX_COORDINATE = 1e6
"""No position coordinate may exceed this (m) in magnitude, as in scene files."""


@dataclass(frozen=True)
class EditState:
    """Start, goal, virtual obstacles and waypoints; a new value per edit (never mutated)."""

    start: Pose
    goal: Pose
    obstacles: tuple[tuple[int, BoxObstacle], ...] = ()
    """(id, box) pairs in creation order."""
    waypoints: tuple[tuple[int, Pose], ...] = ()
    """(id, pose) pairs in the order the path must pass them."""
    next_id: int = 1
    """The id the next obstacle or waypoint gets (ids are never reused within a session)."""
    version: int = field(default=0, compare=False)
    """Counts edits; not part of equality."""

    # ------------------------------------------------------------------ lookups
    def obstacle(self, oid: int) -> BoxObstacle:
        for k, box in self.obstacles:
            if k == oid:
                return box
        raise SessionError(f"no obstacle with id {oid} (ids: {[k for k, _ in self.obstacles]})")

    def waypoint(self, wid: int) -> Pose:
        for k, pose in self.waypoints:
            if k == wid:
                return pose
        raise SessionError(f"no waypoint with id {wid} (ids: {[k for k, _ in self.waypoints]})")

    @property
    def obstacle_map(self) -> dict[int, BoxObstacle]:
        return dict(self.obstacles)

    # ------------------------------------------------------------------ edits → new values
    def with_obstacle(self, box: BoxObstacle) -> tuple[EditState, int]:
        if len(self.obstacles) >= MAX_OBSTACLES:
            raise SessionError(f"too many obstacles: at most {MAX_OBSTACLES} boxes per session")
        oid = self.next_id
        return replace(self, obstacles=self.obstacles + ((oid, box),), next_id=oid + 1), oid

    def with_obstacle_replaced(self, oid: int, box: BoxObstacle) -> EditState:
        self.obstacle(oid)
        return replace(
            self, obstacles=tuple((k, box if k == oid else b) for k, b in self.obstacles)
        )

    def without_obstacle(self, oid: int) -> EditState:
        self.obstacle(oid)
        return replace(self, obstacles=tuple((k, b) for k, b in self.obstacles if k != oid))

    def with_waypoint(self, pose: Pose, index: int | None = None) -> tuple[EditState, int]:
        wid = self.next_id
        items = list(self.waypoints)
        if index is not None and (
            isinstance(index, bool) or not isinstance(index, int | np.integer)
        ):
            raise SessionError(f"waypoint index must be an integer or None, got {index!r}")
        pos = len(items) if index is None else max(0, min(int(index), len(items)))
        items.insert(pos, (wid, pose))
        return replace(self, waypoints=tuple(items), next_id=wid + 1), wid

    def with_waypoint_moved(self, wid: int, pose: Pose) -> EditState:
        self.waypoint(wid)
        return replace(
            self, waypoints=tuple((k, pose if k == wid else p) for k, p in self.waypoints)
        )

    def without_waypoint(self, wid: int) -> EditState:
        self.waypoint(wid)
        return replace(self, waypoints=tuple((k, p) for k, p in self.waypoints if k != wid))


def make_pose(position, yaw: float | None, *, what: str, default_yaw: float = 0.0) -> Pose:
    """A Pose from client input, with an error that names the field when it is not finite."""
    try:
        p = np.asarray(position, dtype=float).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise SessionError(f"{what}: position must be three numbers, got {position!r}") from None
    if p.shape != (3,):
        raise SessionError(f"{what}: position must be three numbers, got {position!r}")
    if not np.all(np.isfinite(p)):
        raise SessionError(f"{what}: position must be finite, got {p.tolist()}")
    if np.any(np.abs(p) > MAX_COORDINATE):
        raise SessionError(
            f"{what}: position must be within {MAX_COORDINATE:g} m of the origin, got {p.tolist()}"
        )
    y = default_yaw if yaw is None else yaw
    try:
        y = float(y)
    except (TypeError, ValueError, OverflowError):
        raise SessionError(f"{what}: yaw must be a number, got {yaw!r}") from None
    if not math.isfinite(y):
        raise SessionError(f"{what}: yaw must be finite, got {y}")
    return Pose(tuple(p), y)


def make_box(center, size, yaw: float, *, what: str = "obstacle") -> BoxObstacle:
    """A BoxObstacle from client input; sizes must be positive, finite and at most 100 m."""
    c = make_pose(center, yaw, what=what)
    try:
        s = np.asarray(size, dtype=float).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise SessionError(f"{what}: size must be three numbers, got {size!r}") from None
    if s.shape != (3,) or not np.all(np.isfinite(s)):
        raise SessionError(f"{what}: size must be three finite numbers, got {size!r}")
    if np.any(s <= 0):
        raise SessionError(f"{what}: size must be positive, got {s.tolist()}")
    if np.any(s > 100):
        raise SessionError(f"{what}: size must be at most 100 m per side, got {s.tolist()}")
    return BoxObstacle(c.position, tuple(float(v) for v in s), c.yaw)
