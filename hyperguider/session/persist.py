"""The glue between session files and a running session: save one, resume one into it.

It works on anything shaped like a Session (`SessionLike`) and imports nothing of the
session facade, so the dependencies run one way: core.py → persist.py → fileformat.py,
reader.py.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypeVar

from ..errors import SessionError, StorageError
from ..mapping.weights import ActionWeights, PositionWeights
from ..planning.world import PlanningWorld
from ..robot import Quadruped, list_robots, urdf_path
from ..scene import Scene, load_scene
from .edits import EditKind
from .fileformat import SceneRef, SessionFile, write_session_file
from .journal import journal_path, read_journal
from .reader import read_session_file
from .state import EditState

log = logging.getLogger(__name__)


class EditsLike(Protocol):
    """What resuming needs of a session's edit log (`Session.edits`, durable.py)."""

    def resume(self, undo, state: EditState, redo, iterations=()) -> None: ...

    def replay(self, records: list[dict[str, Any]], *, source: str = "journal") -> int: ...


class SessionLike(Protocol):
    """What saving and resuming need of a session."""

    scene: Scene
    robot: Quadruped
    world: PlanningWorld

    @property
    def edits(self) -> EditsLike: ...

    def snapshot(self) -> Any: ...

    def set_weights(self, position: PositionWeights, action: ActionWeights) -> None: ...

    def restore(self, state: EditState, what: EditKind = EditKind.RESTORE) -> None: ...


@dataclass(frozen=True)
class Replay:
    """What resuming took from a session file's edit journal."""

    applied: int = 0
    """Journal records re-applied on top of the snapshot."""
    torn_bytes: int = 0
    """Bytes of a torn or damaged journal tail that were dropped."""
    note: str = ""
    """Why records were dropped or the journal ignored ('' when all went in)."""


def robot_ref(robot: Quadruped) -> str:
    """What a session file stores for a loaded robot: its built-in name, else its URDF path."""
    names = {n for n, _ in list_robots()}
    if robot.name in names and urdf_path(robot.name).resolve() == Path(robot.urdf_path).resolve():
        return str(robot.name)
    return str(Path(robot.urdf_path).resolve())


def save_session(
    session: SessionLike, path: str | os.PathLike[str], *, meta: dict[str, Any] | None = None
) -> Any:
    """Write `session` (a consistent snapshot of it) to `path` atomically; the snapshot."""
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
        undo=snap.undo,
        redo=snap.redo,
        journal=snap.journal,
    )
    return snap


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


def resume_into(
    session: SessionLike,
    file: SessionFile | str | os.PathLike[str],
    *,
    history: bool = False,
) -> Replay:
    """Restore a session file's edit state and learned weights into an open session, then
    re-apply the edits its journal holds after the snapshot (`replay_journal`).

    The session must show the same scene (by name), robot and voxel size the file was saved
    with, since weights are keyed by voxel cells of that map; otherwise SessionError. With
    `history` (a freshly opened session) the file's undo and redo stacks and learning
    iterations replace the session's; otherwise the state change is one undoable edit
    ("resume").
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
    if history:
        session.edits.resume(file.undo, file.state, file.redo, file.history)
    else:
        session.restore(file.state, EditKind.RESUME)
    return replay_journal(session, file)


S = TypeVar("S", bound="OpenableSession")


class OpenableSession(SessionLike, Protocol):
    """What `open_session` needs beyond saving and resuming: planning switched on, and closing."""

    autoplan: bool

    def plan(self) -> None: ...

    def close(self) -> None: ...


def open_session(
    path: SessionFile | str | os.PathLike[str],
    factory: Callable[[SessionFile], S],
    *,
    autoplan: bool = False,
) -> S:
    """A new session resumed from a session file: `factory(file)` opens it on the file's scene
    and robot, then the file's whole history and weights go in (`resume_into`). The session is
    closed again when resuming fails (nobody else holds it to close it)."""
    file = path if isinstance(path, SessionFile) else read_session_file(Path(path))
    session = factory(file)
    try:
        resume_into(session, file, history=True)
        session.autoplan = autoplan
        if autoplan:
            session.plan()
    except BaseException:
        session.close()
        raise
    return session


def replay_journal(session: SessionLike, file: SessionFile) -> Replay:
    """Re-apply the records of `file`'s journal that its snapshot does not hold yet.

    A journal that belongs to another snapshot (its id differs from the one the file names)
    is ignored; a torn tail, a gap in the sequence or a record that no longer applies ends the
    replay there, with one warning. Nothing is raised for a damaged journal: the snapshot and
    every intact record before the damage are what the operator gets back.
    """
    path = journal_path(file.path)
    try:
        contents = read_journal(path)
    except StorageError as exc:
        log.warning("%s", exc)
        return Replay(note=str(exc))
    if contents.id is None and not contents.torn_bytes:
        return Replay()
    mark = file.journal
    if mark is None or contents.id != mark.id:
        note = f"{path}: ignored, it belongs to another save of {file.path.name}"
        log.warning("%s", note)
        return Replay(note=note)
    applied, note, expect = 0, contents.problem, mark.seq + 1
    for rec in contents.records:
        if rec["seq"] <= mark.seq:
            continue
        if rec["seq"] != expect:
            note = f"record {expect} is missing"
            break
        try:
            session.edits.replay([rec], source=str(path))
        except SessionError as exc:
            note = str(exc)
            break
        applied, expect = applied + 1, expect + 1
    if note:
        log.warning("%s: replayed %d edit(s), then stopped: %s", path, applied, note)
    elif applied:
        log.info("%s: replayed %d edit(s) made after the last snapshot", path, applied)
    return Replay(applied, contents.torn_bytes, note)


__all__ = [
    "Replay",
    "SessionLike",
    "open_saved_scene",
    "open_session",
    "read_session_file",
    "replay_journal",
    "resume_into",
    "robot_ref",
    "save_session",
]
