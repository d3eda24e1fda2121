"""The difference between two edit states as a small JSON object, and applying it back.

An edit usually changes one pose or one box, so the edit journal (journal.py) records what
changed rather than the whole state (a session may hold 5000 boxes), and a session file stores
its undo and redo stacks as a chain of such differences. `apply_delta(a, delta(a, b)) == b`
for any two states, box and waypoint order included.
"""

from __future__ import annotations

from typing import Any

from ..errors import SessionError
from ..mapping.obstacles import BoxObstacle
from ..pose import Pose
from .state import MAX_OBSTACLES, EditState, make_box, make_pose


def pose_json(p: Pose) -> dict:
    return {"position": list(p.position), "yaw": p.yaw}


def box_json(oid: int, b: BoxObstacle) -> dict:
    return {"id": oid, "center": list(b.center), "size": list(b.size), "yaw": b.yaw}


def waypoint_json(wid: int, p: Pose) -> dict:
    return {"id": wid, "position": list(p.position)}


def delta(a: EditState, b: EditState) -> dict[str, Any]:
    """What turns `a` into `b` (the version is not part of it)."""
    d: dict[str, Any] = {}
    if a.start != b.start:
        d["start"] = pose_json(b.start)
    if a.goal != b.goal:
        d["goal"] = pose_json(b.goal)
    if a.next_id != b.next_id:
        d["next_id"] = b.next_id
    if a.obstacles != b.obstacles:
        old, new = dict(a.obstacles), dict(b.obstacles)
        gone = [k for k in old if k not in new]
        # `is` first: an edit keeps every other box as it was, and comparing each by value made
        # each of n edits O(n) dataclass compares (the fuzz test's 5000 boxes: ~12 s CPU)
        put = [
            box_json(k, box)
            for k, box in b.obstacles
            if old.get(k) is not box and old.get(k) != box
        ]
        if gone:
            d["remove"] = gone
        if put:
            d["put"] = put
        natural = [k for k, _ in a.obstacles if k in new] + [k for k in new if k not in old]
        order = [k for k, _ in b.obstacles]
        if natural != order:
            d["order"] = order
    if a.waypoints != b.waypoints:
        d["waypoints"] = [waypoint_json(k, p) for k, p in b.waypoints]
    return d


def apply_delta(a: EditState, d: Any, *, where: str = "delta") -> EditState:
    """`a` changed by `d` (from `delta`); SessionError naming `where` when `d` is malformed."""
    if not isinstance(d, dict):
        raise SessionError(f"{where}: must be an object, got {type(d).__name__}")
    start = _pose(d["start"], f"{where}.start") if "start" in d else a.start
    goal = _pose(d["goal"], f"{where}.goal") if "goal" in d else a.goal
    next_id = _int(d.get("next_id", a.next_id), f"{where}.next_id")
    boxes = dict(a.obstacles)
    for oid in _list(d.get("remove", []), f"{where}.remove"):
        boxes.pop(_int(oid, f"{where}.remove[]"), None)
    added: list[int] = []
    for i, item in enumerate(_list(d.get("put", []), f"{where}.put")):
        oid, box = _box(item, f"{where}.put[{i}]")
        if oid not in boxes:
            added.append(oid)
        boxes[oid] = box
    if "order" in d:
        order = [_int(k, f"{where}.order[]") for k in _list(d["order"], f"{where}.order")]
        if sorted(order) != sorted(boxes) or len(set(order)) != len(order):
            raise SessionError(f"{where}.order: does not list the boxes' ids once each")
    else:
        order = [k for k, _ in a.obstacles if k in boxes] + added
    if len(order) > MAX_OBSTACLES:
        raise SessionError(f"{where}: more than {MAX_OBSTACLES} boxes")
    waypoints = a.waypoints
    if "waypoints" in d:
        waypoints = tuple(
            _waypoint(w, f"{where}.waypoints[{i}]")
            for i, w in enumerate(_list(d["waypoints"], f"{where}.waypoints"))
        )
    return EditState(
        start=start,
        goal=goal,
        obstacles=tuple((k, boxes[k]) for k in order),
        waypoints=waypoints,
        next_id=next_id,
        version=a.version,
    )


def _list(v: Any, where: str) -> list:
    if not isinstance(v, list):
        raise SessionError(f"{where}: must be an array, got {type(v).__name__}")
    return v


def _int(v: Any, where: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise SessionError(f"{where}: must be an integer >= 0, got {v!r}")
    return v


def _table(v: Any, where: str) -> dict:
    if not isinstance(v, dict):
        raise SessionError(f"{where}: must be an object, got {type(v).__name__}")
    return v


def _pose(v: Any, where: str) -> Pose:
    t = _table(v, where)
    return make_pose(t.get("position"), t.get("yaw", 0.0), what=where)


def _box(v: Any, where: str) -> tuple[int, BoxObstacle]:
    t = _table(v, where)
    return _int(t.get("id"), f"{where}.id"), make_box(
        t.get("center"), t.get("size"), t.get("yaw", 0.0), what=where
    )


def _waypoint(v: Any, where: str) -> tuple[int, Pose]:
    t = _table(v, where)
    return _int(t.get("id"), f"{where}.id"), make_pose(t.get("position"), 0.0, what=where)


def chain(states: list[EditState] | tuple[EditState, ...], top: EditState) -> list[dict]:
    """A stack of states (oldest first) as differences walking down from `top`: the first
    turns `top` into the stack's last (newest) entry, the next that into the one below."""
    out, cur = [], top
    for s in reversed(states):
        out.append(delta(cur, s))
        cur = s
    return out


def unchain(deltas: Any, top: EditState, *, where: str) -> tuple[EditState, ...]:
    """The inverse of `chain`: the stack of states, oldest first."""
    states, cur = [], top
    for i, d in enumerate(_list(deltas, where)):
        cur = apply_delta(cur, d, where=f"{where}[{i}]")
        states.append(cur)
    return tuple(reversed(states))


__all__ = ["apply_delta", "box_json", "chain", "delta", "pose_json", "unchain", "waypoint_json"]
