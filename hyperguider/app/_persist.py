"""Save and load an operator session into a folder: the edit state as JSON plus the learned
weights (hyperguider.mapping.save_weights). Kept in one small module so that full persistence
can replace it without touching the app."""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import SessionError
from ..mapping import load_weights, save_weights
from ..pose import Pose
from ..session.state import EditState, make_box, make_pose

FORMAT = "hyperguider-session"
VERSION = 1
STATE_FILE = "session.json"
WEIGHTS_FILE = "weights.npz"


def state_to_dict(state: EditState) -> dict:
    def pose(p: Pose) -> dict:
        return {"position": list(p.position), "yaw": p.yaw}

    return {
        "start": pose(state.start),
        "goal": pose(state.goal),
        "obstacles": [
            {"id": oid, "center": list(b.center), "size": list(b.size), "yaw": b.yaw}
            for oid, b in state.obstacles
        ],
        "waypoints": [{"id": wid, **pose(p)} for wid, p in state.waypoints],
        "next_id": state.next_id,
    }


def state_from_dict(data: dict, where: str) -> EditState:
    """An EditState from `state_to_dict` output; SessionError names the bad field."""
    try:
        start = make_pose(
            data["start"]["position"], data["start"].get("yaw", 0.0), what=f"{where}: start"
        )
        goal = make_pose(
            data["goal"]["position"], data["goal"].get("yaw", 0.0), what=f"{where}: goal"
        )
        obstacles = tuple(
            (
                int(o["id"]),
                make_box(o["center"], o["size"], o.get("yaw", 0.0), what=f"{where}: obstacle"),
            )
            for o in data.get("obstacles", [])
        )
        waypoints = tuple(
            (int(w["id"]), make_pose(w["position"], 0.0, what=f"{where}: waypoint"))
            for w in data.get("waypoints", [])
        )
        ids = [k for k, _ in obstacles] + [k for k, _ in waypoints]
        next_id = max([int(data.get("next_id", 1)), *[k + 1 for k in ids]])
    except (KeyError, TypeError, AttributeError, ValueError) as exc:
        if isinstance(exc, SessionError):
            raise
        raise SessionError(f"{where}: malformed edit state ({type(exc).__name__}: {exc})") from None
    if len(set(ids)) != len(ids):
        raise SessionError(f"{where}: obstacle and waypoint ids must be unique, got {ids}")
    return EditState(
        start=start, goal=goal, obstacles=obstacles, waypoints=waypoints, next_id=next_id
    )


def save_session(session, folder: str | Path) -> Path:
    """Write the session's edit state and learned weights into `folder`; returns the JSON path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    meta = {
        "scene": session.scene.name,
        "scene_path": str(session.scene.path) if session.scene.path else None,
        "robot": session.robot.name,
        "voxel_size": session.world.voxel_size,
    }
    save_weights(folder / WEIGHTS_FILE, session.position_weights, session.action_weights, meta=meta)
    doc = {"format": FORMAT, "version": VERSION, **meta, "state": state_to_dict(session.state)}
    path = folder / STATE_FILE
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(doc, indent=1))
    tmp.replace(path)
    return path


def read_session_file(path: str | Path) -> dict:
    """The JSON document of a saved session (a folder or its session.json), checked."""
    path = Path(path)
    if path.is_dir():
        path = path / STATE_FILE
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise SessionError(f"{path}: session file not found") from None
    except (OSError, ValueError) as exc:
        raise SessionError(f"{path}: not a session file ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise SessionError(f"{path}: not a HyperGuider session file (format {doc.get('format')!r})")
    if not isinstance(doc.get("version"), int) or doc["version"] > VERSION:
        raise SessionError(
            f"{path}: session format version {doc.get('version')!r} is not supported"
        )
    vs = doc.get("voxel_size")
    if vs is not None and not (isinstance(vs, int | float) and math.isfinite(vs) and vs > 0):
        raise SessionError(f"{path}: voxel_size must be a positive number, got {vs!r}")
    doc["_path"] = str(path)
    return doc


def load_session(session, path: str | Path) -> None:
    """Restore a saved edit state and weights into `session` (the edit is undoable)."""
    doc = read_session_file(path)
    where = doc["_path"]
    if doc.get("scene") not in (None, session.scene.name):
        raise SessionError(
            f"{where}: saved for scene {doc['scene']!r}, the session shows {session.scene.name!r}"
        )
    state = state_from_dict(doc.get("state", {}), where)
    weights = Path(where).parent / WEIGHTS_FILE
    if weights.exists():
        pos, act, _ = load_weights(weights)
        session.set_weights(pos, act)
    session.restore(state, "load")
