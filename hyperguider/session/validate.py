"""Checks of a start, goal or waypoint against the map before an edit is accepted, so a bad
pose is refused at once (with the reason) instead of failing later on the planner thread."""

from __future__ import annotations

import numpy as np

from ..errors import InvalidPoseError
from ..planning.world import box_contains
from ..planning.world_model import WorldModel
from ..pose import Pose
from .state import EditState


def check_free(model: WorldModel, pose: Pose, what: str, state: EditState) -> None:
    """Refuse a start/goal/waypoint outside the map, in scene geometry or in one of `state`'s
    boxes. Reads only the immutable model, so it runs on the caller's thread, under the
    session's lock together with the edit it guards."""
    spec = model.spec
    idx = spec.world_to_index(pose.xyz)
    where = tuple(np.round(pose.xyz, 3).tolist())
    if not spec.contains(idx):
        lo, hi = spec.origin_array, spec.upper
        raise InvalidPoseError(
            f"{what} {where} is outside the map "
            f"(x {lo[0]:.2f}..{hi[0]:.2f}, y {lo[1]:.2f}..{hi[1]:.2f}, "
            f"z {lo[2]:.2f}..{hi[2]:.2f})"
        )
    if model.grid.occupied[tuple(idx)]:
        raise InvalidPoseError(f"{what} {where} is inside the scene geometry")
    for oid, box in state.obstacles:
        if box_contains(box, pose.xyz):
            raise InvalidPoseError(f"{what} {where} is inside obstacle {oid}")


__all__ = ["check_free"]
