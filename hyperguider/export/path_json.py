"""The `hyperguider-path` JSON document: the lossless export of a plan (every state's trunk
pose, joint angles, feet, support and swing leg, plus the global path and the run's metrics).
Defined here once; the CLI (`--path`, `--export x.json`), the app's export button and
`Session.export` all write it. Format: docs/formats.md."""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import ExportError
from ..planning.local_planner import RobotState
from ._plan import DEFAULT_SPEED, FRAME, PlanExport, quat_xyzw, time_axis

FORMAT = "hyperguider-path"
VERSION = 1
"""Readers accept every version up to theirs; fields added later leave it unchanged."""


def _floats(a) -> list:
    return np.asarray(a, dtype=float).tolist()


def _wxyz(rotation: np.ndarray) -> list[float]:
    x, y, z, w = quat_xyzw(rotation)
    return [float(w), float(x), float(y), float(z)]


def _time_law(plan: PlanExport, speed: float) -> dict:
    """The bounds the time law timed `time_s` with (docs/formats.md, *Time axis*)."""
    from ..planning.timing import GaitTiming

    timing = GaitTiming(max_speed=float(speed))
    swing, shift = timing.phases(plan.robot.standing_height)
    trunk, foot = timing.accelerations(plan.robot)
    return {
        "max_speed": timing.max_speed,
        "max_turn_rate": timing.max_turn_rate,
        "swing_s": swing,
        "shift_s": shift,
        "zmp_tolerance": timing.zmp_tolerance,
        "max_trunk_accel": trunk,
        "max_foot_accel": foot,
        "joint_velocity_limits": "urdf",
    }


def path_document(plan: PlanExport, speed: float = DEFAULT_SPEED) -> dict:
    """The plan as plain JSON-able data (see docs/formats.md for every field)."""
    times = time_axis(plan.robot, plan.states, speed)
    states = [
        {
            "position": _floats(s.position),
            "wxyz": _wxyz(s.rotation),
            "joints": _floats(np.asarray(s.joints).reshape(4, 3)),
            "feet": _floats(np.asarray(s.feet).reshape(4, 3)),
            "on_surface": [bool(v) for v in np.asarray(s.on_surface).reshape(4)],
            "swing": int(s.swing),
            "touchdown": (None if getattr(s, "touchdown", None) is None else _floats(s.touchdown)),
            "touchdown_on": bool(getattr(s, "touchdown_on", False)),
            "time_s": float(t),
        }
        for s, t in zip(plan.states, times, strict=True)
    ]
    return {
        "format": FORMAT,
        "version": VERSION,
        "scene": plan.scene.name,
        "robot": plan.robot.name,
        "frame": FRAME,
        "trunk_link": plan.trunk_frame,
        "edit_version": plan.edit_version,
        "voxel_size": plan.voxel_size,
        "speed": float(speed),
        "time_law": _time_law(plan, speed),
        "legs": [leg.name for leg in plan.robot.legs],
        "joint_names": [list(leg.joint_names) for leg in plan.robot.legs],
        "start": {"position": list(plan.start.position), "yaw": plan.start.yaw},
        "goal": {"position": list(plan.goal.position), "yaw": plan.goal.yaw},
        "states": states,
        "global_path": _floats(plan.global_path.reshape(-1, 3)),
        "obstacles": [
            {"id": int(k), "center": list(b.center), "size": list(b.size), "yaw": b.yaw}
            for k, b in plan.obstacles
        ],
        "stats": dataclasses.asdict(plan.stats) if plan.stats is not None else None,
        "iterations": [dataclasses.asdict(it) for it in plan.iterations],
    }


def write_path_document(plan: PlanExport, path: str | os.PathLike[str], **kwargs) -> Path:
    """Write `path_document(plan)` to `path` (overwrites); returns the path."""
    out = Path(path)
    doc = path_document(plan, **kwargs)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1) + "\n")
    return out


@dataclass(frozen=True)
class PathDocument:
    """A `hyperguider-path` file read back: its header and its states as RobotStates."""

    header: dict
    """Every top-level field except `states` and `global_path`."""
    states: tuple[RobotState, ...]
    times: np.ndarray
    """(S,) seconds of each state at the document's speed."""
    global_path: np.ndarray
    """(N, 3) world points."""


def _touchdown(state: dict) -> dict:
    """The swing foot's landing point, when the document has one (fields since issue 8)."""
    t = state.get("touchdown")
    if t is None:
        return {}
    return {
        "touchdown": np.asarray(t, dtype=float).reshape(3),
        "touchdown_on": bool(state.get("touchdown_on", False)),
    }


def read_path_document(path: str | os.PathLike[str]) -> PathDocument:
    """Read and check a `hyperguider-path` file; ExportError names the file and the problem."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise ExportError(f"{p}: not a readable JSON file ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ExportError(f"{p}: not a {FORMAT} document")
    version = doc.get("version")
    if not isinstance(version, int) or not 1 <= version <= VERSION:
        raise ExportError(f"{p}: {FORMAT} version {version!r} (this reader knows 1..{VERSION})")
    states, times = [], []
    try:
        for k, s in enumerate(doc["states"]):
            w, x, y, z = (float(v) for v in s["wxyz"])
            joints = np.asarray(s["joints"], dtype=float)
            feet = np.asarray(s["feet"], dtype=float)
            if joints.shape != (4, 3) or feet.shape != (4, 3):
                raise ExportError(f"{p}: state {k}: joints and feet must be 4x3")
            states.append(
                RobotState(
                    position=np.asarray(s["position"], dtype=float).reshape(3),
                    rotation=Rotation.from_quat([x, y, z, w]).as_matrix(),
                    joints=joints,
                    feet=feet,
                    on_surface=np.asarray(s.get("on_surface", [True] * 4), dtype=bool),
                    swing=int(s.get("swing", -1)),
                    **_touchdown(s),
                )
            )
            times.append(float(s.get("time_s", np.nan)))
        global_path = np.asarray(doc.get("global_path", []), dtype=float).reshape(-1, 3)
    except (KeyError, TypeError, ValueError) as exc:
        raise ExportError(f"{p}: malformed {FORMAT} document ({exc!r})") from None
    header = {k: v for k, v in doc.items() if k not in ("states", "global_path")}
    return PathDocument(header, tuple(states), np.asarray(times), global_path)
