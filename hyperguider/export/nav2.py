"""The followed path as Nav2 waypoints, and Nav2 waypoints as a route to plan.

The file is YAML with one key, `poses`: a list of `geometry_msgs/PoseStamped` in the field
layout ROS 2 prints and parses (`header.frame_id`, `header.stamp.sec/nanosec`,
`pose.position.x/y/z`, `pose.orientation.x/y/z/w`). That is exactly the goal of Nav2's
`nav2_msgs/action/FollowWaypoints` (and, before Kilted, `NavigateThroughPoses`), so
`ros2 action send_goal /follow_waypoints nav2_msgs/action/FollowWaypoints "$(cat FILE)"`
sends it as is, and a nav2_simple_commander script builds its PoseStamped list from it in a few
lines (docs/formats.md). Poses are in `map`, stamp 0 ("the latest transform" to tf), headed
along the path about z (Nav2 plans in the plane; z carries the trunk height for us)."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from ..errors import ExportError
from ..pose import Pose
from ._plan import FRAME, PlanExport, require

DEFAULT_SPACING = 0.5
"""Metres of trunk path between two exported waypoints (the last pose is always the goal)."""


def check_spacing(spacing: float) -> float:
    if not (isinstance(spacing, int | float) and math.isfinite(spacing) and spacing > 0):
        raise ExportError(f"waypoint spacing must be a positive number of metres, got {spacing!r}")
    return float(spacing)


def path_waypoints(plan: PlanExport, spacing: float = DEFAULT_SPACING) -> list[Pose]:
    """Poses along the local path about every `spacing` metres of trunk travel, the first
    after the start, the last at the goal; each with the trunk's heading there."""
    spacing = check_spacing(spacing)
    states = plan.states
    p = np.array([s.position for s in states], dtype=float)
    walked = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    picks, next_at = [], spacing
    for k in range(1, len(states)):
        if walked[k] >= next_at:
            picks.append(k)
            next_at = walked[k] + spacing
    if not picks or picks[-1] != len(states) - 1:
        picks.append(len(states) - 1)
    out = []
    for k in picks:
        R = np.asarray(states[k].rotation, dtype=float)
        out.append(Pose(p[k], math.atan2(R[1, 0], R[0, 0])))
    return out


def nav2_document(poses: list[Pose], frame: str = FRAME) -> dict:
    """The YAML document (a FollowWaypoints goal) for `poses`."""
    return {
        "poses": [
            {
                "header": {"frame_id": frame, "stamp": {"sec": 0, "nanosec": 0}},
                "pose": {
                    "position": dict(zip("xyz", (float(v) for v in pose.position), strict=True)),
                    "orientation": {
                        "x": 0.0,
                        "y": 0.0,
                        "z": math.sin(pose.yaw / 2),
                        "w": math.cos(pose.yaw / 2),
                    },
                },
            }
            for pose in poses
        ]
    }


def write_nav2_waypoints(
    plan: PlanExport, path: str | os.PathLike[str], *, spacing: float = DEFAULT_SPACING
) -> Path:
    """Write the followed path as Nav2 waypoints to `path` (.yaml, overwrites)."""
    yaml = require("yaml", "The Nav2 waypoint")
    out = Path(path)
    poses = path_waypoints(plan, spacing)
    header = (
        f"# Nav2 waypoints from HyperGuider: scene {plan.scene.name}, robot {plan.robot.name}, "
        f"{len(poses)} poses every ~{spacing:g} m of the planned path, frame {FRAME}.\n"
        "# ros2 action send_goal /follow_waypoints nav2_msgs/action/FollowWaypoints "
        f'"$(cat {out.name})"\n'
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        out.write_text(header + yaml.safe_dump(nav2_document(poses), sort_keys=False))
    except OSError as exc:
        raise ExportError(f"cannot write the Nav2 waypoints {out}: {exc.strerror}") from None
    return out


def _number(where: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ExportError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _field(where: str, mapping, key: str):
    if not isinstance(mapping, dict):
        raise ExportError(f"{where}: expected a mapping, got {type(mapping).__name__}")
    if key not in mapping:
        raise ExportError(f"{where}: missing {key!r}")
    return mapping[key]


def read_nav2_waypoints(path: str | os.PathLike[str]) -> list[Pose]:
    """The poses of a Nav2 waypoint YAML (`poses:` of PoseStamped, or a bare list of them;
    a plain Pose without header is accepted too). Frames must be `map` (or empty); every
    problem is one ExportError naming the file and the field."""
    yaml = require("yaml", "The Nav2 waypoint")
    src = Path(path)
    try:
        doc = yaml.safe_load(src.read_text())
    except OSError as exc:
        raise ExportError(f"{src}: cannot read the waypoints: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ExportError(f"{src}: not a text file") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" (line {mark.line + 1})" if mark is not None else ""
        raise ExportError(f"{src}: not valid YAML{at}") from None
    items = _field(str(src), doc, "poses") if isinstance(doc, dict) else doc
    if not isinstance(items, list) or not items:
        raise ExportError(f"{src}: poses: expected a non-empty list of geometry_msgs/PoseStamped")
    out = []
    for i, item in enumerate(items):
        where = f"{src}: poses[{i}]"
        if isinstance(item, dict) and "header" in item:
            frame = _field(f"{where}.header", item["header"], "frame_id")
            if frame not in ("", FRAME, "/" + FRAME):
                raise ExportError(
                    f"{where}.header.frame_id: {frame!r}; only {FRAME!r} can be planned in"
                )
        pose = _field(where, item, "pose") if isinstance(item, dict) and "pose" in item else item
        where += ".pose" if pose is not item else ""
        pos = _field(where, pose, "position")
        xyz = [_number(f"{where}.position.{k}", _field(f"{where}.position", pos, k)) for k in "xyz"]
        ori = pose.get("orientation") if isinstance(pose, dict) else None
        yaw = 0.0
        if ori is not None:
            q = [
                _number(f"{where}.orientation.{k}", _field(f"{where}.orientation", ori, k))
                for k in "xyzw"
            ]
            n = math.sqrt(sum(v * v for v in q))
            if n < 1e-6:
                raise ExportError(f"{where}.orientation: a zero quaternion is no heading")
            x, y, z, w = (v / n for v in q)
            yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        out.append(Pose(tuple(xyz), yaw))
    return out
