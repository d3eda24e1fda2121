"""What each edit verb does to an `EditState`, as pure functions of the client's input.

Each returns the `make` callable that `EditLog.apply` runs under the session's lock: it reads
what it keeps (a box's size, a pose's yaw) from the state it is given, so two clients editing
the same thing at once never lose one another's change. Input errors are raised when the
callable is built (at once, on the caller's thread), map checks when it runs. No threads, no
Session: `Session` (core.py) is the surface that names and applies them.
"""

from __future__ import annotations

from dataclasses import replace

from ..planning.world_model import WorldModel
from ..pose import Pose
from .durable import Make
from .state import EditState, make_box, make_pose
from .validate import check_free


def free_pose(
    model: WorldModel, position, yaw, name: str, state: EditState, default_yaw: float
) -> Pose:
    """A start/goal/waypoint pose from client input, checked against `state`'s boxes."""
    pose = make_pose(position, yaw, what=name, default_yaw=default_yaw)
    check_free(model, pose, name, state)
    return pose


def set_start(model: WorldModel, position, yaw: float | None) -> Make:
    """Move the start pose; `yaw` None keeps the current heading."""
    make_pose(position, yaw, what="start")  # bad input raises here, at once
    return lambda s: replace(s, start=free_pose(model, position, yaw, "start", s, s.start.yaw))


def set_goal(model: WorldModel, position, yaw: float | None) -> Make:
    """Move the goal pose; `yaw` None keeps the current heading."""
    make_pose(position, yaw, what="goal")
    return lambda s: replace(s, goal=free_pose(model, position, yaw, "goal", s, s.goal.yaw))


def add_obstacle(center, size, yaw: float, made: list[int]) -> Make:
    """Add a box; the new id is appended to `made` when the state is made."""
    box = make_box(center, size, yaw)

    def make(s: EditState) -> EditState:
        new, oid = s.with_obstacle(box)
        made.append(oid)
        return new

    return make


def move_obstacle(obstacle_id: int, center, yaw: float | None) -> Make:
    """Move (and optionally turn) a box, keeping its size as it is when the edit applies."""
    make_pose(center, yaw, what="obstacle")

    def make(s: EditState) -> EditState:
        old = s.obstacle(obstacle_id)
        box = make_box(center, old.size, old.yaw if yaw is None else yaw)
        return s.with_obstacle_replaced(obstacle_id, box)

    return make


def resize_obstacle(obstacle_id: int, size) -> Make:
    """Give a box a new size, keeping its centre and heading as they are when it applies."""

    def make(s: EditState) -> EditState:
        old = s.obstacle(obstacle_id)
        return s.with_obstacle_replaced(obstacle_id, make_box(old.center, size, old.yaw))

    return make


def add_waypoint(model: WorldModel, position, index: int | None, made: list[int]) -> Make:
    """Insert a waypoint at `index` (None: last); its id is appended to `made`."""

    def make(s: EditState) -> EditState:
        new, wid = s.with_waypoint(free_pose(model, position, 0.0, "waypoint", s, 0.0), index)
        made.append(wid)
        return new

    return make


def move_waypoint(model: WorldModel, waypoint_id: int, position) -> Make:
    """Move a waypoint (checked against the boxes of the state it applies to)."""
    make_pose(position, 0.0, what="waypoint")
    return lambda s: s.with_waypoint_moved(
        waypoint_id, free_pose(model, position, 0.0, "waypoint", s, 0.0)
    )


def route(model: WorldModel, poses: list[Pose], source: str) -> Make:
    """Take a route (a Nav2 waypoint file's poses): the last pose becomes the goal, the others
    the waypoints, in order; a pose in geometry or a box refuses the whole edit."""
    waypoints = [make_pose(p.position, 0.0, what="waypoint") for p in poses[:-1]]
    goal = make_pose(poses[-1].position, poses[-1].yaw, what="goal")

    def make(s: EditState) -> EditState:
        for i, pose in enumerate(waypoints):
            check_free(model, pose, f"waypoint {i + 1} of {source}", s)
        check_free(model, goal, f"goal (last pose) of {source}", s)
        new = replace(s, waypoints=(), goal=goal)
        for pose in waypoints:
            new, _ = new.with_waypoint(pose)
        return new

    return make


__all__ = [
    "add_obstacle",
    "add_waypoint",
    "free_pose",
    "move_obstacle",
    "move_waypoint",
    "resize_obstacle",
    "route",
    "set_goal",
    "set_start",
]
