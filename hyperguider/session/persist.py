"""Session files: one JSON document holding everything needed to resume an operator's work.

A session file names its scene and robot (by built-in name or file path), records the voxel
size, the edit state (start, goal, obstacle boxes, waypoints), the learned weights and a
summary of the last planning result. It is one file so that a save is atomic with one rename:
readers see either the previous complete file or the new complete file, never a mix, even
when the writer is killed mid-save. The format is specified field by field in
docs/sessions.md; nothing is pickled, and every field is checked on reading, so a damaged,
hand-edited or newer file raises `SessionError` naming the file and the field.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import os
import tempfile
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import HyperGuiderError, SessionError
from ..mapping.weights import N_ACTIONS, ActionWeights, PositionWeights
from ..planning.learning import IterationStats
from ..pose import Pose
from .state import MAX_OBSTACLES, EditState, make_box, make_pose

if TYPE_CHECKING:  # only for annotations: core imports nothing from here
    from .core import PlanResult, Session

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
        from ..scene._load import builtin_dir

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
        plan = result.global_plan
        cells = None if plan is None else np.asarray(plan.cells, dtype=np.int64).reshape(-1, 3)
        return cls(stats=result.stats, trunk=trunk, global_cells=cells)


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
            "position": _weights_to_json(position_weights),
            "action": _weights_to_json(action_weights),
        },
        "history": [s.to_dict() for s in history],
        "result": None if summary is None else _result_to_json(summary),
        "meta": {} if meta is None else meta,
    }
    try:
        text = json.dumps(doc, allow_nan=False, separators=(",", ":"))
    except (TypeError, ValueError) as exc:
        raise SessionError(f"{path}: session cannot be written as JSON ({exc})") from None
    atomic_write(path, text.encode("utf-8") + b"\n")


def _state_to_json(state: EditState) -> dict:
    def pose(p: Pose) -> dict:
        return {"position": list(p.position), "yaw": p.yaw}

    return {
        "start": pose(state.start),
        "goal": pose(state.goal),
        "obstacles": [
            {"id": oid, "center": list(b.center), "size": list(b.size), "yaw": b.yaw}
            for oid, b in state.obstacles
        ],
        "waypoints": [{"id": wid, "position": list(p.position)} for wid, p in state.waypoints],
        "next_id": state.next_id,
    }


def _weights_to_json(weights: PositionWeights | ActionWeights) -> dict:
    keys, values = weights.to_arrays()
    return {"keys": keys.tolist(), "values": values.tolist()}


def _result_to_json(summary: ResultSummary) -> dict:
    cells = summary.global_cells
    return {
        "stats": summary.stats.to_dict(),
        "trunk": np.asarray(summary.trunk, dtype=float).tolist(),
        "global_cells": None if cells is None else np.asarray(cells, dtype=np.int64).tolist(),
    }


# The lock per target file: threads of one process never write the same file at once, so the
# newest save is also the last rename.
_PATH_LOCKS: dict[str, threading.Lock] = {}
_PATH_LOCKS_GUARD = threading.Lock()


def _path_lock(path: Path) -> threading.Lock:
    key = os.path.abspath(path)
    with _PATH_LOCKS_GUARD:
        lock = _PATH_LOCKS.get(key)
        if lock is None:
            lock = _PATH_LOCKS[key] = threading.Lock()
        return lock


def atomic_write(path: str | os.PathLike[str], data: bytes) -> None:
    """Replace `path` with `data` so that no reader or crash ever sees a partial file.

    The temporary file is `.<name>.<pid>.<random>.tmp` beside `path`; one left behind by a
    killed process (its pid no longer alive) is removed by the next write to the same path, so
    at most one stale temporary file exists per path. Raises SessionError on I/O failure.
    """
    path = Path(path)
    folder = path.parent
    with _path_lock(path):
        _remove_stale_temps(path)
        try:
            fd, tmp = tempfile.mkstemp(
                dir=folder, prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp"
            )
        except OSError as exc:
            raise SessionError(f"{path}: cannot write session file: {_why(exc)}") from exc
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException as exc:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            if isinstance(exc, OSError):
                raise SessionError(f"{path}: cannot write session file: {_why(exc)}") from exc
            raise
        _fsync_dir(folder)


def _why(exc: OSError) -> str:
    return f"{exc.strerror or exc}" + (f" ({exc.filename})" if exc.filename else "")


def _fsync_dir(folder: Path) -> None:
    """Make the rename itself durable (POSIX); a no-op where folders cannot be opened."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return False  # under the path lock no thread of ours is writing this path
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError, OverflowError):
        return True
    return True


def _temp_pid(path: Path, name: str) -> int | None:
    """The writer's pid when `name` is a temporary file of a write to `path`
    (`.<name>.<pid>.<random>.tmp`; the random part of mkstemp has no dots), else None."""
    prefix = f".{path.name}."
    if not (name.startswith(prefix) and name.endswith(".tmp")):
        return None
    parts = name[len(prefix) : -len(".tmp")].split(".")
    if len(parts) != 2 or not parts[0].isdigit() or not parts[1]:
        return None
    return int(parts[0])


def _remove_stale_temps(path: Path) -> None:
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return  # mkstemp will report the real problem
    for entry in entries:
        pid = _temp_pid(path, entry.name)
        if pid is None or _pid_alive(pid):
            continue
        try:
            os.unlink(entry.path)
        except OSError:
            pass


def temp_files(path: str | os.PathLike[str]) -> list[Path]:
    """Temporary files of writes to `path` currently in the folder (in progress or stale)."""
    path = Path(path)
    return sorted(
        p for p in path.parent.glob(f".{path.name}.*.tmp") if _temp_pid(path, p.name) is not None
    )


# ================================================================== reading
def _reject_constant(name: str) -> float:
    raise ValueError(f"non-finite number {name} (JSON has no NaN or Infinity)")


def _parse_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"number {text} is too large to be finite")
    return value


def read_session_file(path: str | os.PathLike[str]) -> SessionFile:
    """Read and check a session file; the file is only read, never changed.

    A missing, unreadable, truncated, corrupt or non-JSON file, a wrong `format`, a `version`
    newer than SESSION_VERSION (or below 1), a missing field, a wrongly typed field or a
    non-finite number raises SessionError naming the file and the field.
    """
    path = Path(path)
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise SessionError(f"{path}: session file not found") from None
    except IsADirectoryError:
        raise SessionError(f"{path}: is a folder, not a session file") from None
    except OSError as exc:
        raise SessionError(f"{path}: cannot read session file: {_why(exc)}") from None
    if len(data) > MAX_FILE_BYTES:
        raise SessionError(f"{path}: larger than {MAX_FILE_BYTES} bytes; not a session file")
    if not data.strip():
        raise SessionError(f"{path}: empty file, not a session file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SessionError(f"{path}: not a session file (not UTF-8 text: {exc.reason})") from None
    try:
        doc = json.loads(text, parse_constant=_reject_constant, parse_float=_parse_float)
    except json.JSONDecodeError as exc:
        hint = " (the file is truncated)" if exc.pos >= len(text.rstrip()) else ""
        raise SessionError(f"{path}: not valid JSON{hint}: {exc.msg} at {exc.pos}") from None
    except (ValueError, RecursionError) as exc:
        raise SessionError(f"{path}: not a usable session file: {exc}") from None
    r = _Reader(str(path))
    return r.session(doc, path)


class _Reader:
    """Typed field access with errors that name the file and the key path."""

    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, where: str, message: str) -> SessionError:
        return SessionError(
            f"{self.source}: {where}: {message}" if where else f"{self.source}: {message}"
        )

    def get(self, obj: dict, key: str, where: str, *, optional: bool = False) -> Any:
        sub = f"{where}.{key}" if where else key
        if key not in obj:
            if optional:
                return None
            raise self.error(sub, "is required but missing")
        return obj[key]

    def table(self, value: Any, where: str) -> dict:
        if not isinstance(value, dict):
            raise self.error(where, f"must be an object, got {_kind(value)}")
        return value

    def array(self, value: Any, where: str, n: int | None = None) -> list:
        if not isinstance(value, list):
            raise self.error(where, f"must be an array, got {_kind(value)}")
        if n is not None and len(value) != n:
            raise self.error(where, f"must hold {n} values, got {len(value)}")
        return value

    def number(self, value: Any, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(where, f"must be a number, got {_kind(value)}")
        try:
            out = float(value)
        except OverflowError:
            raise self.error(where, f"number {value} is too large") from None
        if not math.isfinite(out):
            raise self.error(where, f"must be finite, got {value}")
        return out

    def integer(self, value: Any, where: str, lo: int | None = None, hi: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(where, f"must be an integer, got {_kind(value)}")
        if lo is not None and value < lo:
            raise self.error(where, f"must be at least {lo}, got {value}")
        if hi is not None and value > hi:
            raise self.error(where, f"must be at most {hi}, got {value}")
        return value

    def string(self, value: Any, where: str) -> str:
        if not isinstance(value, str):
            raise self.error(where, f"must be a string, got {_kind(value)}")
        return value

    def boolean(self, value: Any, where: str) -> bool:
        if not isinstance(value, bool):
            raise self.error(where, f"must be true or false, got {_kind(value)}")
        return value

    def vec(self, value: Any, where: str, n: int = 3) -> list[float]:
        items = self.array(value, where, n)
        return [self.number(v, f"{where}[{i}]") for i, v in enumerate(items)]

    # ------------------------------------------------------------------ sections
    def session(self, doc: Any, path: Path) -> SessionFile:
        if not isinstance(doc, dict):
            raise self.error("", f"not a session file (the document is {_kind(doc)})")
        fmt = doc.get("format")
        if fmt != SESSION_FORMAT:
            raise self.error("format", f"is {fmt!r}, expected {SESSION_FORMAT!r}")
        version = self.integer(self.get(doc, "version", ""), "version")
        if version > SESSION_VERSION:
            raise self.error(
                "version",
                f"the file has format version {version}, written by a newer HyperGuider; "
                f"this one reads versions up to {SESSION_VERSION}",
            )
        if version < 1:
            raise self.error("version", f"must be at least 1, got {version}")
        saved_at = self.string(self.get(doc, "saved_at", ""), "saved_at")
        scene = self.scene(self.get(doc, "scene", ""))
        robot = self.string(self.get(doc, "robot", ""), "robot")
        if not robot:
            raise self.error("robot", "must not be empty")
        voxel_size = self.number(self.get(doc, "voxel_size", ""), "voxel_size")
        if not voxel_size > 0:
            raise self.error("voxel_size", f"must be positive, got {voxel_size}")
        state = self.state(self.table(self.get(doc, "state", ""), "state"))
        weights = self.table(self.get(doc, "weights", ""), "weights")
        pos = self.weights(self.get(weights, "position", "weights"), "weights.position", 3)
        act = self.weights(self.get(weights, "action", "weights"), "weights.action", 4)
        history_raw = self.get(doc, "history", "", optional=True)
        history = tuple(
            self.stats(s, f"history[{i}]")
            for i, s in enumerate(self.array([] if history_raw is None else history_raw, "history"))
        )
        result_raw = self.get(doc, "result", "", optional=True)
        result = None if result_raw is None else self.result(result_raw)
        meta_raw = self.get(doc, "meta", "", optional=True)
        meta = {} if meta_raw is None else self.table(meta_raw, "meta")
        return SessionFile(
            path=path,
            version=version,
            saved_at=saved_at,
            scene=scene,
            robot=robot,
            voxel_size=voxel_size,
            state=state,
            position_weights=pos,
            action_weights=act,
            history=history,
            result=result,
            meta=meta,
        )

    def scene(self, value: Any) -> SceneRef:
        t = self.table(value, "scene")
        name = self.string(self.get(t, "name", "scene"), "scene.name")
        builtin = self.get(t, "builtin", "scene", optional=True)
        if builtin is not None:
            builtin = self.string(builtin, "scene.builtin")
        raw_path = self.get(t, "path", "scene", optional=True)
        scene_path = None if raw_path is None else Path(self.string(raw_path, "scene.path"))
        return SceneRef(name=name, builtin=builtin, path=scene_path)

    def pose(self, value: Any, where: str, *, yaw: bool = True) -> Pose:
        t = self.table(value, where)
        position = self.vec(self.get(t, "position", where), f"{where}.position")
        y = self.number(self.get(t, "yaw", where), f"{where}.yaw") if yaw else 0.0
        return make_pose(position, y, what=f"{self.source}: {where}")

    def state(self, t: dict) -> EditState:
        start = self.pose(self.get(t, "start", "state"), "state.start")
        goal = self.pose(self.get(t, "goal", "state"), "state.goal")
        obstacles = []
        raw = self.array(self.get(t, "obstacles", "state"), "state.obstacles")
        if len(raw) > MAX_OBSTACLES:
            raise self.error(
                "state.obstacles", f"holds {len(raw)} boxes; a session has at most {MAX_OBSTACLES}"
            )
        for i, o in enumerate(raw):
            where = f"state.obstacles[{i}]"
            o = self.table(o, where)
            oid = self.integer(self.get(o, "id", where), f"{where}.id", lo=1)
            center = self.vec(self.get(o, "center", where), f"{where}.center")
            size = self.vec(self.get(o, "size", where), f"{where}.size")
            yaw = self.number(self.get(o, "yaw", where), f"{where}.yaw")
            box = make_box(center, size, yaw, what=f"{self.source}: {where}")
            obstacles.append((oid, box))
        waypoints = []
        raw = self.array(self.get(t, "waypoints", "state"), "state.waypoints")
        for i, w in enumerate(raw):
            where = f"state.waypoints[{i}]"
            w = self.table(w, where)
            wid = self.integer(self.get(w, "id", where), f"{where}.id", lo=1)
            waypoints.append((wid, self.pose(w, where, yaw=False)))
        next_id = self.integer(self.get(t, "next_id", "state"), "state.next_id", lo=1)
        ids = [k for k, _ in obstacles] + [k for k, _ in waypoints]
        if len(set(ids)) != len(ids):
            dup = sorted({k for k in ids if ids.count(k) > 1})
            raise self.error("state", f"obstacle and waypoint ids must be unique; repeated: {dup}")
        if ids and next_id <= max(ids):
            raise self.error(
                "state.next_id", f"must exceed every obstacle and waypoint id ({max(ids)})"
            )
        return EditState(
            start=start,
            goal=goal,
            obstacles=tuple(obstacles),
            waypoints=tuple(waypoints),
            next_id=next_id,
        )

    def weights(self, value: Any, where: str, width: int) -> Any:
        t = self.table(value, where)
        keys = self.array(self.get(t, "keys", where), f"{where}.keys")
        values = self.array(self.get(t, "values", where), f"{where}.values")
        if len(keys) != len(values):
            raise self.error(where, f"has {len(keys)} keys but {len(values)} values")
        out = PositionWeights() if width == 3 else ActionWeights()
        seen: set[tuple[int, ...]] = set()
        for i, (k, v) in enumerate(zip(keys, values, strict=True)):
            kw = f"{where}.keys[{i}]"
            items = self.array(k, kw, width)
            key = tuple(
                self.integer(x, f"{kw}[{j}]", lo=-_MAX_KEY - 1, hi=_MAX_KEY)
                for j, x in enumerate(items)
            )
            if width == 4 and not 0 <= key[3] < N_ACTIONS:
                raise self.error(f"{kw}[3]", f"action index must be in 0..{N_ACTIONS - 1}")
            if key in seen:
                raise self.error(kw, f"repeats the key {list(key)}")
            seen.add(key)
            w = self.number(v, f"{where}.values[{i}]")
            if w < 0:
                raise self.error(f"{where}.values[{i}]", f"weights are costs >= 0, got {w}")
            out.set(key, w)
        return out

    def stats(self, value: Any, where: str) -> IterationStats:
        t = self.table(value, where)
        kwargs: dict[str, Any] = {}
        for f in dataclasses.fields(IterationStats):
            sub = f"{where}.{f.name}"
            has_default = f.default is not dataclasses.MISSING
            raw = self.get(t, f.name, where, optional=has_default)
            if raw is None and has_default:
                continue
            kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
            if kind == "int":
                kwargs[f.name] = self.integer(raw, sub)
            elif kind == "float":
                kwargs[f.name] = self.number(raw, sub)
            elif kind == "bool":
                kwargs[f.name] = self.boolean(raw, sub)
            else:
                kwargs[f.name] = self.string(raw, sub)
        return IterationStats(**kwargs)

    def result(self, value: Any) -> ResultSummary:
        t = self.table(value, "result")
        stats = self.stats(self.get(t, "stats", "result"), "result.stats")
        raw = self.array(self.get(t, "trunk", "result"), "result.trunk")
        trunk = np.array(
            [self.vec(p, f"result.trunk[{i}]") for i, p in enumerate(raw)], dtype=float
        ).reshape(-1, 3)
        raw_cells = self.get(t, "global_cells", "result", optional=True)
        cells = None
        if raw_cells is not None:
            rows = self.array(raw_cells, "result.global_cells")
            cells = np.array(
                [
                    [
                        self.integer(x, f"result.global_cells[{i}][{j}]")
                        for j, x in enumerate(self.array(c, f"result.global_cells[{i}]", 3))
                    ]
                    for i, c in enumerate(rows)
                ],
                dtype=np.int64,
            ).reshape(-1, 3)
        return ResultSummary(stats=stats, trunk=trunk, global_cells=cells)


def _kind(value: Any) -> str:
    return {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "an array",
        dict: "an object",
        type(None): "null",
    }.get(type(value), type(value).__name__)


# ================================================================== sessions
def robot_ref(robot) -> str:
    """What a session file stores for a loaded robot: its built-in name, else its URDF path."""
    from ..robot import list_robots, urdf_path

    names = {n for n, _ in list_robots()}
    if robot.name in names and urdf_path(robot.name).resolve() == Path(robot.urdf_path).resolve():
        return str(robot.name)
    return str(Path(robot.urdf_path).resolve())


def save_session(
    session: Session, path: str | os.PathLike[str], *, meta: dict[str, Any] | None = None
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


def _open_scene(file: SessionFile):
    from ..scene import load_scene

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


def load_session(
    path: str | os.PathLike[str] | SessionFile,
    *,
    session_factory: Callable[[SessionFile], Session] | None = None,
    autoplan: bool = False,
) -> Session:
    """A new Session resumed from a session file.

    The scene comes from the file's scene reference (built-in name or TOML path), the robot and
    voxel size from the file; `session_factory(file)` replaces that step (e.g. for scenes built
    in memory). The file's edit state and weights are then restored (`resume_into`). Planning
    starts only when `autoplan` (the caller usually plans or learns next).
    """
    from .core import Session

    file = path if isinstance(path, SessionFile) else read_session_file(path)
    if session_factory is not None:
        session = session_factory(file)
    else:
        try:
            scene = _open_scene(file)
            session = Session(scene, file.robot, voxel_size=file.voxel_size, autoplan=False)
        except SessionError:
            raise
        except HyperGuiderError as exc:
            raise SessionError(f"{file.path}: cannot open the saved session: {exc}") from exc
    try:
        resume_into(session, file)
        session.autoplan = autoplan
        if autoplan:
            session.plan()
    except BaseException:
        session.close()  # never handed out, so nobody else would close it
        raise
    return session


def resume_into(session: Session, file: SessionFile | str | os.PathLike[str]) -> None:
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
    "MAX_FILE_BYTES",
    "SESSION_FORMAT",
    "SESSION_VERSION",
    "ResultSummary",
    "SceneRef",
    "SessionFile",
    "atomic_write",
    "load_session",
    "read_session_file",
    "resume_into",
    "robot_ref",
    "save_session",
    "temp_files",
    "write_session_file",
]
