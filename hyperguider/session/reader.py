"""Reading session files: every field is checked, so a damaged, hand-edited or newer file
raises `SessionError` naming the file and the field (the format: fileformat.py and
docs/sessions.md). The file is only read, never changed."""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import os_reason
from ..errors import SessionError, type_name
from ..mapping.weights import N_ACTIONS, ActionWeights, PositionWeights
from ..planning.learning import IterationStats
from ..planning.reasons import StopReason
from ..pose import Pose
from .delta import unchain
from .fileformat import (
    MAX_FILE_BYTES,
    SESSION_FORMAT,
    SESSION_VERSION,
    JournalMark,
    ResultSummary,
    SceneRef,
    SessionFile,
)
from .state import MAX_OBSTACLES, EditState, make_box, make_pose

_MAX_KEY = 2**31 - 1
"""Weight keys are stored as int32 (see PositionWeights.to_arrays)."""


def _kind(value: Any) -> str:
    return type_name(value)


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
        raise SessionError(f"{path}: cannot read session file: {os_reason(exc)}") from None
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


def weights_from_json(record: dict, source: str) -> tuple[PositionWeights, ActionWeights]:
    """The "position" and "action" weights of a journal record (checked as in a file)."""
    r = _Reader(source)
    pos = r.weights(r.get(record, "position", ""), "position", 3)
    act = r.weights(r.get(record, "action", ""), "action", 4)
    return pos, act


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

    def choice(self, value: Any, where: str, names: type[StopReason]) -> StopReason:
        """One of a str enum's values (a stop reason), or a one-line error listing them."""
        text = self.string(value, where)
        try:
            return names(text)
        except ValueError:
            known = ", ".join(repr(n.value) for n in names)
            raise self.error(where, f"must be one of {known}, got {text[:40]!r}") from None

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
        undo, redo = self.edits(self.get(doc, "edits", "", optional=True), state)
        journal_raw = self.get(doc, "journal", "", optional=True)
        journal = None
        if journal_raw is not None:
            t = self.table(journal_raw, "journal")
            journal = JournalMark(
                id=self.string(self.get(t, "id", "journal"), "journal.id"),
                seq=self.integer(self.get(t, "seq", "journal"), "journal.seq", lo=0),
            )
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
            undo=undo,
            redo=redo,
            journal=journal,
        )

    def edits(self, value: Any, state: EditState) -> tuple[tuple, tuple]:
        """The undo and redo stacks (stored as differences walking down from `state`)."""
        if value is None:
            return (), ()
        t = self.table(value, "edits")
        try:
            return tuple(
                unchain(self.get(t, key, "edits", optional=True) or [], state, where=key)
                for key in ("undo", "redo")
            )
        except SessionError as exc:
            raise self.error("edits", str(exc)) from None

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
            if kind == "StopReason":
                kwargs[f.name] = self.choice(raw, sub, StopReason)
            elif kind == "int":
                kwargs[f.name] = self.integer(raw, sub)
            elif kind == "float":
                kwargs[f.name] = self.number(raw, sub)
            elif kind == "bool":
                kwargs[f.name] = self.boolean(raw, sub)
            else:
                kwargs[f.name] = self.string(raw, sub)
        if "stop_reason" not in kwargs:  # written before stop reasons had names
            text, reached = kwargs.get("partial_reason", ""), kwargs["reached_goal"]
            kwargs["stop_reason"] = StopReason.from_legacy(text, reached)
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


__all__ = ["read_session_file"]
