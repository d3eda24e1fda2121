"""The glue between session files and a running session: save one, resume one into it.

It works on anything shaped like a Session (`SessionLike`) and imports nothing of the
session facade, so the dependencies run one way: core.py → persist.py → fileformat.py,
reader.py.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Protocol

from ..errors import SessionError
from ..mapping.weights import ActionWeights, PositionWeights
from ..planning.world import PlanningWorld
from ..robot import Quadruped, list_robots, urdf_path
from ..scene import Scene, load_scene
from .fileformat import SceneRef, SessionFile, write_session_file
from .reader import read_session_file
from .state import EditState


class SessionLike(Protocol):
    """What saving and resuming need of a session."""

    scene: Scene
    robot: Quadruped
    world: PlanningWorld

    def snapshot(self) -> Any: ...

    def set_weights(self, position: PositionWeights, action: ActionWeights) -> None: ...

    def restore(self, state: EditState, what: str = "restore") -> None: ...


def robot_ref(robot: Quadruped) -> str:
    """What a session file stores for a loaded robot: its built-in name, else its URDF path."""
    names = {n for n, _ in list_robots()}
    if robot.name in names and urdf_path(robot.name).resolve() == Path(robot.urdf_path).resolve():
        return str(robot.name)
    return str(Path(robot.urdf_path).resolve())


def save_session(
    session: SessionLike, path: str | os.PathLike[str], *, meta: dict[str, Any] | None = None
) -> None:
    """Write `session` (a consistent snapshot of it) to `path` atomically."""
    snap = session.snapshot()
    write_session_file(
        path,
        scene_ref=SceneRef.of(session.scene),
        robot=robot_ref(session.robot),
        voxel_size=session.world.voxel_size,
        state=snap.state,
        position_weights=PositionWeights.from_arrays(*snap.position_weights),
        action_weights=ActionWeights.from_arrays(*snap.action_weights),
        result=snap.result,
        history=snap.history,
        meta=meta,
    )


def open_saved_scene(file: SessionFile) -> Scene:
    """The scene a session file refers to (built-in name or TOML path)."""
    ref = file.scene
    if ref.builtin is not None:
        return load_scene(ref.builtin)
    if ref.path is not None:
        scene_path = ref.path if ref.path.is_absolute() else file.path.parent / ref.path
        return load_scene(scene_path)
    raise SessionError(
        f"{file.path}: scene {ref.name!r} was built in memory and has no scene file; "
        "pass session_factory to load_session"
    )


def resume_into(session: SessionLike, file: SessionFile | str | os.PathLike[str]) -> None:
    """Restore a session file's edit state and learned weights into an open session.

    The session must show the same scene (by name), robot and voxel size the file was saved
    with, since weights are keyed by voxel cells of that map; otherwise SessionError. The state
    change is one undoable edit ("resume").
    """
    if not isinstance(file, SessionFile):
        file = read_session_file(file)
    if session.scene.name != file.scene.name:
        raise SessionError(
            f"{file.path}: saved for scene {file.scene.name!r}, the session shows "
            f"{session.scene.name!r}"
        )
    mine = robot_ref(session.robot)
    if mine != file.robot and session.robot.name != file.robot:
        raise SessionError(f"{file.path}: saved for robot {file.robot!r}, the session has {mine!r}")
    if not math.isclose(session.world.voxel_size, file.voxel_size, rel_tol=1e-9):
        raise SessionError(
            f"{file.path}: saved with voxel size {file.voxel_size} m, the session maps at "
            f"{session.world.voxel_size} m (learned weights are per voxel)"
        )
    session.set_weights(file.position_weights, file.action_weights)
    session.restore(file.state, "resume")


__all__ = [
    "SessionLike",
    "open_saved_scene",
    "read_session_file",
    "resume_into",
    "robot_ref",
    "save_session",
]
