"""The session file format: what a session file holds, as Python objects, and how they are
written (one JSON document, replaced atomically). Field by field in docs/sessions.md.

A session file names its scene and robot (by built-in name or file path), records the voxel
size, the edit state (start, goal, obstacle boxes, waypoints), the learned weights and a
summary of the last planning result. It is one file so that a save is atomic with one rename:
readers see either the previous complete file or the new complete file, never a mix, even
when the writer is killed mid-save. Nothing is pickled; `reader.py` checks every field.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..atomic import atomic_write
from ..errors import SessionError, StorageError
from ..mapping.weights import ActionWeights, PositionWeights
from ..planning.learning import IterationStats
from ..scene._load import builtin_dir
from .delta import box_json as _box_json
from .delta import chain, pose_json, waypoint_json
from .state import EditState

if TYPE_CHECKING:  # annotations only; the scheduler imports nothing from the file format
    from .results import PlanResult

SESSION_FORMAT = "hyperguider-session"
"""Value of the `format` field of a session file."""
SESSION_VERSION = 1
"""Highest session file version this code reads (and the one it writes)."""
MAX_FILE_BYTES = 256 * 1024 * 1024
"""Larger files are refused unread (a session with 5000 boxes and 10^6 weights is ~60 MB)."""
_MAX_KEY = 2**31 - 1
"""Weight keys are stored as int32 (see PositionWeights.to_arrays)."""


# ================================================================== what a file holds
@dataclass(frozen=True)
class JournalMark:
    """Which edit journal continues a snapshot, and how far the snapshot already covers it."""

    id: str
    """The journal's id (its header holds the same)."""
    seq: int
    """The last journal record the snapshot includes; replay starts after it."""


@dataclass(frozen=True)
class SceneRef:
    """How a session file names its scene, so that loading can find it again."""

    name: str
    """The scene's name (`Scene.name`), checked when resuming into an open session."""
    builtin: str | None = None
    """Name to pass to `load_scene` when the scene is a built-in (its file stem), else None."""
    path: Path | None = None
    """Absolute path of the scene's TOML file; None for scenes built in memory."""

    @classmethod
    def of(cls, scene) -> SceneRef:
        """The reference of a loaded `Scene`."""
        path = None if scene.path is None else Path(scene.path).resolve()
        builtin = None
        if path is not None and path.parent == builtin_dir().resolve():
            builtin = path.stem
        return cls(name=str(scene.name), builtin=builtin, path=path)


@dataclass(frozen=True, eq=False)
class ResultSummary:
    """What a session file keeps of the last planning result: enough to show and compare it,
    not the full 18-variable local states (they are recomputed by planning again)."""

    stats: IterationStats
    """The iteration's row of the paper's Table I."""
    trunk: np.ndarray = field(repr=False)
    """(N, 3) float trunk positions of the local path, start to end."""
    global_cells: np.ndarray | None = field(default=None, repr=False)
    """(M, 3) int cells of the global plan the local path followed, or None."""

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ResultSummary):
            return NotImplemented
        cells_equal = (self.global_cells is None and other.global_cells is None) or (
            self.global_cells is not None
            and other.global_cells is not None
            and np.array_equal(self.global_cells, other.global_cells)
        )
        return self.stats == other.stats and np.array_equal(self.trunk, other.trunk) and cells_equal

    @classmethod
    def of(cls, result: PlanResult) -> ResultSummary:
        """The summary of a session's `PlanResult`."""
        trunk = np.array([s.position for s in result.states], dtype=float).reshape(-1, 3)
        return cls(stats=result.stats, trunk=trunk, global_cells=result.global_cells())


@dataclass(frozen=True)
class SessionFile:
    """A session file's content as Python objects (what `read_session_file` returns)."""

    path: Path
    """The file it was read from."""
    version: int
    """Format version of the file (1)."""
    saved_at: str
    """ISO 8601 UTC time of the save, e.g. '2025-01-31T12:00:00.123456+00:00'."""
    scene: SceneRef
    """Which scene the session ran on."""
    robot: str
    """Built-in robot name, or the absolute path of its URDF."""
    voxel_size: float
    """Voxel edge (m) of the map the weights' cells refer to."""
    state: EditState
    """Start, goal, obstacles, waypoints and the id counter."""
    position_weights: PositionWeights
    """Learned positional weights w(q_D)."""
    action_weights: ActionWeights
    """Learned action weights f̂(a, q_D)."""
    history: tuple[IterationStats, ...] = ()
    """Iterations of the last learning run (the session's `snapshot().history`)."""
    result: ResultSummary | None = None
    """The last completed result for `state`, or None when there was none."""
    meta: dict[str, Any] = field(default_factory=dict)
    """A JSON object chosen by the writer (the app's camera, a note, ...); not interpreted."""
    undo: tuple[EditState, ...] = ()
    """The states undo leads back to, oldest first (bounded by the session's history limit)."""
    redo: tuple[EditState, ...] = ()
    """The states redo leads forward to, oldest first."""
    journal: JournalMark | None = None
    """The edit journal that continues this snapshot, when the session kept one."""


# ================================================================== writing
def write_session_file(
    path: str | os.PathLike[str],
    *,
    scene_ref: SceneRef,
    robot: str,
    voxel_size: float,
    state: EditState,
    position_weights: PositionWeights,
    action_weights: ActionWeights,
    result: PlanResult | ResultSummary | None = None,
    history: tuple[IterationStats, ...] | list[IterationStats] = (),
    meta: dict[str, Any] | None = None,
    undo: tuple[EditState, ...] = (),
    redo: tuple[EditState, ...] = (),
    journal: JournalMark | None = None,
) -> None:
    """Write a session file atomically: a temporary file in the same folder is written, flushed
    and fsynced, then renamed over `path`, and the folder is fsynced. A crash or kill at any
    moment leaves either the old file or the new one at `path`, never a partial one.

    Raises SessionError for unwritable content (non-finite numbers, a meta that is not JSON)
    or when the file cannot be written (missing folder, disk full, permissions).
    """
    path = Path(path)
    if not isinstance(state, EditState):
        raise SessionError(f"{path}: state must be an EditState, got {type(state).__name__}")
    if not isinstance(scene_ref, SceneRef):
        raise SessionError(f"{path}: scene_ref must be a SceneRef, got {type(scene_ref).__name__}")
    try:
        vs = float(voxel_size)
    except (TypeError, ValueError):
        raise SessionError(f"{path}: voxel_size must be a number, got {voxel_size!r}") from None
    if not (math.isfinite(vs) and vs > 0):
        raise SessionError(f"{path}: voxel_size must be a finite positive number, got {vs}")
    if isinstance(result, ResultSummary | None):
        summary = result
    else:
        summary = ResultSummary.of(result)
    doc = {
        "format": SESSION_FORMAT,
        "version": SESSION_VERSION,
        "saved_at": _dt.datetime.now(_dt.UTC).isoformat(),
        "scene": {
            "name": scene_ref.name,
            "builtin": scene_ref.builtin,
            "path": None if scene_ref.path is None else str(scene_ref.path),
        },
        "robot": str(robot),
        "voxel_size": vs,
        "state": _state_to_json(state),
        "weights": {
            "position": weights_json(position_weights),
            "action": weights_json(action_weights),
        },
        "history": [s.to_dict() for s in history],
        "result": None if summary is None else _result_to_json(summary),
        "meta": {} if meta is None else meta,
        "edits": {"undo": chain(undo, state), "redo": chain(redo, state)},
    }
    if journal is not None:
        doc["journal"] = {"id": journal.id, "seq": int(journal.seq)}
    try:
        text = json.dumps(doc, allow_nan=False, separators=(",", ":"))
    except (TypeError, ValueError) as exc:
        raise SessionError(f"{path}: session cannot be written as JSON ({exc})") from None
    try:
        atomic_write(path, text.encode("utf-8") + b"\n")
    except StorageError as exc:
        raise SessionError(str(exc)) from exc


def _state_to_json(state: EditState) -> dict:
    return {
        "start": pose_json(state.start),
        "goal": pose_json(state.goal),
        "obstacles": [_box_json(oid, b) for oid, b in state.obstacles],
        "waypoints": [waypoint_json(wid, p) for wid, p in state.waypoints],
        "next_id": state.next_id,
    }


def weights_json(weights: PositionWeights | ActionWeights) -> dict:
    """Learned weights as the file stores them: {"keys": [[i, j, k(, a)], ...], "values"}."""
    keys, values = weights.to_arrays()
    return {"keys": keys.tolist(), "values": values.tolist()}


def _result_to_json(summary: ResultSummary) -> dict:
    cells = summary.global_cells
    return {
        "stats": summary.stats.to_dict(),
        "trunk": np.asarray(summary.trunk, dtype=float).tolist(),
        "global_cells": None if cells is None else np.asarray(cells, dtype=np.int64).tolist(),
    }


__all__ = [
    "MAX_FILE_BYTES",
    "SESSION_FORMAT",
    "SESSION_VERSION",
    "JournalMark",
    "ResultSummary",
    "SceneRef",
    "SessionFile",
    "weights_json",
    "write_session_file",
]
