"""Plans out of the tool: the `hyperguider-path` JSON (lossless), ROS 2 bags, Foxglove MCAP
and Nav2 waypoints, one module each, all written from a `PlanExport` (plain data from one
session snapshot), and the live Foxglove view of a session (`foxglove_live`). Used by the CLI,
the app's export button and `Session.export`. No UI imports. Formats: docs/formats.md;
Foxglove: docs/foxglove.md."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ExportError
from ._plan import DEFAULT_SPEED as DEFAULT_SPEED
from ._plan import FRAME as FRAME
from ._plan import PlanExport as PlanExport
from ._plan import plan_export as plan_export
from ._plan import time_axis as time_axis
from .nav2 import read_nav2_waypoints as read_nav2_waypoints
from .nav2 import write_nav2_waypoints as write_nav2_waypoints
from .path_json import PathDocument as PathDocument
from .path_json import path_document as path_document
from .path_json import read_path_document as read_path_document
from .path_json import write_path_document as write_path_document

FORMATS = ("json", "mcap", "rosbag2")
"""Export formats: our JSON, Foxglove MCAP, a ROS 2 bag folder."""


def guess_format(path: str | os.PathLike[str]) -> str:
    """The format a path's extension asks for: .json → json, .mcap → mcap, none or .bag →
    rosbag2 (a bag is a folder)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".json":
        return "json"
    if suffix == ".mcap":
        return "mcap"
    if suffix in ("", ".bag"):
        return "rosbag2"
    raise ExportError(
        f"cannot tell the export format of {os.fspath(path)!r} from {suffix!r}: use .json, "
        ".mcap, a folder name without extension (ROS 2 bag), or give the format"
    )


def check_export(
    path: str | os.PathLike[str],
    *,
    format: str | None = None,
    speed: float = DEFAULT_SPEED,
    frame_prefix: str = "",
) -> str:
    """Refuse a bad target before any planning is spent on it: an unknown format or extension,
    a bad speed or frame prefix, a ROS 2 bag folder that exists already. Returns the format."""
    from ._plan import check_prefix, check_speed

    check_prefix(frame_prefix)
    fmt = guess_format(path) if format is None else format
    if fmt not in FORMATS:
        raise ExportError(f"unknown export format {fmt!r}; formats are: {', '.join(FORMATS)}")
    check_speed(speed)
    if fmt == "rosbag2" and Path(path).exists():
        raise ExportError(f"{os.fspath(path)} already exists; a ROS 2 bag is a new folder")
    return fmt


def export_plan(
    plan: PlanExport,
    path: str | os.PathLike[str],
    *,
    format: str | None = None,
    speed: float = DEFAULT_SPEED,
    storage: str = "sqlite3",
    start_ns: int | None = None,
    frame_prefix: str = "",
) -> Path:
    """Write `plan` to `path` in `format` (default: from the extension, see guess_format);
    `speed` (m/s) times the walk, `storage` picks the bag's storage plugin, `start_ns` the
    first timestamp (default: now), `frame_prefix` ('plan/') goes before the robot's frames
    and the topics of a bag or MCAP (not /tf, /tf_static, nor the world frame `map`), so the
    plan can be shown beside a running robot. Returns the written file or folder."""
    fmt = guess_format(path) if format is None else format
    if fmt == "json":
        if frame_prefix:
            raise ExportError("--frame-prefix is for ROS 2 bags and MCAP files, not the JSON")
        return write_path_document(plan, path, speed=speed)
    if fmt == "mcap":
        from .foxglove_mcap import write_mcap

        return write_mcap(plan, path, speed=speed, start_ns=start_ns, frame_prefix=frame_prefix)
    if fmt == "rosbag2":
        from .rosbag import write_rosbag

        return write_rosbag(
            plan, path, speed=speed, storage=storage, start_ns=start_ns, frame_prefix=frame_prefix
        )
    raise ExportError(f"unknown export format {fmt!r}; formats are: {', '.join(FORMATS)}")


def export_session(session, path: str | os.PathLike[str], **kwargs) -> Path:
    """Write a session's latest completed plan (see export_plan for the options)."""
    return export_plan(plan_export(session), path, **kwargs)


__all__ = [
    "DEFAULT_SPEED",
    "FORMATS",
    "FRAME",
    "PathDocument",
    "PlanExport",
    "check_export",
    "export_plan",
    "export_session",
    "guess_format",
    "path_document",
    "plan_export",
    "read_nav2_waypoints",
    "read_path_document",
    "time_axis",
    "write_nav2_waypoints",
    "write_path_document",
]
