"""The operator's handles on the edit state: start and goal gizmos (position and yaw), virtual
obstacle boxes with their gizmos, waypoint gizmos. Drags go to the session through the edit
pump (`_edit_pump.py`), at a bounded rate.

Preview and commit: while a gizmo moves, each pose (the latest one, at most every
`_edit_pump.PREVIEW_INTERVAL_S`) is only *previewed* (the global path alone, nothing learned,
nothing in the history); the pose is committed as an edit (local planner and learning) when the
drag ends or when the hand has rested on it for `REST_S`."""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser
import viser.transforms as vtf

from ..errors import SessionError
from ._edit_pump import EditPump
from ._gizmo_key import GOAL, START, GizmoKey, Handle
from ._redraw import Redraw

log = logging.getLogger(__name__)

START_COLOR = (40, 190, 80)
GOAL_COLOR = (220, 50, 50)
BOX_COLOR = (235, 140, 40)
SELECTED_COLOR = (250, 200, 40)
WAYPOINT_COLOR = (120, 80, 220)

REST_S = 0.4
"""A gizmo held still this long mid-drag is committed as if let go: long enough that a hand
moving on (pointer updates come every ~16 ms while it moves) never commits a pose it passes
through, short enough to feel like the plan follows a pause (the usual dwell time of 0.3-0.5 s
for hover actions)."""


def finite_vector(value, n: int, what: str) -> np.ndarray:
    """`value` as n finite floats, or SessionError naming `what` (client input is untrusted)."""
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise SessionError(f"{what} must be {n} numbers, got {value!r}") from None
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise SessionError(f"{what} must be {n} finite numbers, got {np.asarray(value).tolist()}")
    return v


def yaw_from_wxyz(wxyz) -> float:
    """Heading about world z of a gizmo's quaternion (its roll and pitch are dropped)."""
    q = finite_vector(wxyz, 4, "orientation")
    norm = float(np.linalg.norm(q))
    if norm < 1e-9:
        raise SessionError("orientation quaternion is zero")
    w, x, y, z = q / norm
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def yaw_wxyz(yaw: float) -> np.ndarray:
    return vtf.SO3.from_z_radians(float(yaw)).wxyz


@dataclass(frozen=True)
class EditHooks:
    """What the edit layer needs of the app, handed in as callables (not the app itself)."""

    session: Callable[[], Any]
    """The Session on show now (the app swaps it when the operator loads another)."""
    edit_done: Callable[[], None]
    """A committed edit went in (the app clears its last refusal)."""
    edit_failed: Callable[[str], None]
    """A committed edit was refused: the message to report (notified and in the status)."""
    redraw: Callable[[Redraw], None]
    """Ask the draw thread to redraw these flags."""


class EditLayer:
    """Draws the edit state as gizmos and turns gizmo drags into session edits."""

    def __init__(self, server: viser.ViserServer, hooks: EditHooks) -> None:
        self.server = server
        self.hooks = hooks
        self.pump = EditPump(self._edit_failed)
        self.dragging: set[GizmoKey] = set()
        self._lock = threading.RLock()
        self.gizmos: dict[GizmoKey, viser.TransformControlsHandle] = {}
        self.visuals: dict[GizmoKey, list] = {}
        self.boxes: dict[int, viser.BoxHandle] = {}
        self.drawn: dict[GizmoKey, object] = {}
        self.selected: int | None = None
        self.scale = 0.4
        self.on_select: Callable[[int], None] | None = None

    # ------------------------------------------------------------------ drags → edits
    def drag(self, key: GizmoKey, position, wxyz, phase: str = "update") -> None:
        """What a gizmo callback does: queue a preview of `key` at this pose (and its commit,
        should the hand rest here), or at drag end the commit itself.

        key: which gizmo (`GizmoKey`, with the session's id); phase: start/update/end."""
        with self._lock:
            if phase == "start":
                self.dragging.add(key)
                return
            if phase == "end":
                self.dragging.discard(key)
        session = self.hooks.session()
        final = phase == "end"
        try:
            pos = finite_vector(position, 3, f"{key} position")
            yaw = yaw_from_wxyz(wxyz)
        except SessionError as exc:
            self._edit_failed(key, exc, final)
            return

        def send(preview: bool) -> None:
            if self.hooks.session() is not session:
                return  # the scene was switched meanwhile
            if key.handle is Handle.START:
                session.set_start(pos, yaw, preview=preview)
            elif key.handle is Handle.GOAL:
                session.set_goal(pos, yaw, preview=preview)
            elif key.handle is Handle.OBSTACLE and key.id is not None:
                session.move_obstacle(key.id, pos, yaw, preview=preview)
            elif key.handle is Handle.WAYPOINT and key.id is not None:
                session.move_waypoint(key.id, pos, preview=preview)
            if not preview:
                self.hooks.edit_done()

        if final:
            self.pump.submit(key, lambda: send(False), final=True)
        else:
            self.pump.submit(key, lambda: send(True))
            self.pump.defer(key, lambda: send(False), REST_S)

    def _edit_failed(self, key: GizmoKey, exc: BaseException, final: bool) -> None:
        if not final:
            # Mid-drag (a preview, or the commit of a rested pose): the preview layer already
            # says quietly what is wrong there; nothing flashes for a pose passed through.
            log.debug("mid-drag edit of %s refused: %s", key, exc)
            return
        self.hooks.edit_failed(f"{key}: {exc}")
        self.drawn.pop(key, None)  # put the gizmo back where the session has it
        self.hooks.redraw(Redraw.STATE)

    def _gizmo(
        self, key: GizmoKey, name: str, pose_pos, yaw: float, **kw
    ) -> viser.TransformControlsHandle:
        g = self.server.scene.add_transform_controls(
            name,
            scale=self.scale,
            position=np.asarray(pose_pos, dtype=float),
            wxyz=yaw_wxyz(yaw),
            depth_test=False,
            line_width=3.0,
            **kw,
        )

        @g.on_update
        async def _(event: viser.TransformControlsEvent) -> None:
            # Async: runs in order on the event loop and only queues (no waiting here).
            self.drag(key, event.target.position, event.target.wxyz, event.phase)

        self.gizmos[key] = g
        return g

    def busy(self) -> bool:
        """A drag is in progress, or one just let go whose commit the pump has not sent yet
        (either still counts as a drag for what is drawn)."""
        return bool(self.dragging) or not self.pump.flush(0.0)

    def flush(self, timeout: float = 5.0) -> bool:
        """Wait until every edit the gizmos queued was sent to the session (tests, render)."""
        return self.pump.flush(timeout)

    # ------------------------------------------------------------------ state → drawing
    def clear(self) -> None:
        with self._lock:
            for g in self.gizmos.values():
                g.remove()
            self.gizmos.clear()
            self.visuals.clear()
            self.boxes.clear()
            self.drawn.clear()
            self.selected = None

    def _remove(self, key: GizmoKey) -> None:
        g = self.gizmos.pop(key, None)
        if g is not None:
            g.remove()  # children (markers, boxes) go with it
        self.visuals.pop(key, None)
        self.drawn.pop(key, None)

    def _place(self, key: GizmoKey, position, yaw: float) -> bool:
        """Move a gizmo to the session's pose; False when the gizmo had to be dropped.

        viser stores a client's gizmo update without checking it, so a malformed pose (say four
        numbers) sits in the handle and makes the next assignment raise; such a gizmo is removed
        and made anew by the next sync."""
        if key in self.dragging:
            return True
        g = self.gizmos[key]
        try:
            g.position = np.asarray(position, dtype=float)
            g.wxyz = yaw_wxyz(yaw)
        except Exception:
            log.warning("gizmo %s held a malformed pose from a client; recreating it", key)
            self._remove(key)
            if key.handle is Handle.OBSTACLE and key.id is not None:
                self.boxes.pop(key.id, None)
            self.hooks.redraw(Redraw.STATE)
            return False
        return True

    def _marker(self, key: GizmoKey, name: str, color, label: str, heading: bool) -> None:
        items = [
            self.server.scene.add_icosphere(
                f"{name}/marker", radius=self.scale * 0.12, color=color
            ),
            self.server.scene.add_label(f"{name}/label", label, position=(0, 0, self.scale * 0.35)),
        ]
        if heading:
            items.append(
                self.server.scene.add_arrows(
                    f"{name}/heading",
                    np.array([[[0, 0, 0], [self.scale * 0.9, 0, 0]]], np.float32),
                    colors=color,
                    shaft_radius=self.scale * 0.03,
                    head_radius=self.scale * 0.07,
                    head_length=self.scale * 0.15,
                )
            )
        self.visuals[key] = items

    def sync(self, state, voxel_size: float) -> None:
        """Make the gizmos match `state` (gizmos being dragged keep the operator's pose)."""
        with self._lock:
            self.scale = max(0.25, 6 * voxel_size)
            for key, pose, color in (
                (START, state.start, START_COLOR),
                (GOAL, state.goal, GOAL_COLOR),
            ):
                if key not in self.gizmos:
                    name = f"/edit/{key.handle.value}"
                    self._gizmo(key, name, pose.position, pose.yaw, disable_sliders=True)
                    self._marker(key, name, color, key.handle.value, heading=True)
                    self.drawn[key] = pose
                elif self.drawn.get(key) != pose and self._place(key, pose.position, pose.yaw):
                    self.drawn[key] = pose
            boxes = dict(state.obstacles)
            for oid in [k for k in self.boxes if k not in boxes]:
                self._remove(GizmoKey.obstacle(oid))
                self.boxes.pop(oid, None)
                if self.selected == oid:
                    self.selected = None
            for oid, box in boxes.items():
                key = GizmoKey.obstacle(oid)
                name = f"/edit/obstacles/o{oid}"
                if key not in self.gizmos:
                    self._gizmo(key, name, box.center, box.yaw, disable_sliders=True)
                    handle = self.server.scene.add_box(
                        f"{name}/box",
                        color=SELECTED_COLOR if oid == self.selected else BOX_COLOR,
                        dimensions=tuple(box.size),
                        opacity=0.75,
                    )

                    @handle.on_click
                    def _(event, oid=oid) -> None:
                        self.select(oid)

                    self.boxes[oid] = handle
                    self.drawn[key] = box
                elif self.drawn.get(key) != box and self._place(key, box.center, box.yaw):
                    sx, sy, sz = (float(v) for v in box.size)
                    self.boxes[oid].dimensions = (sx, sy, sz)
                    self.drawn[key] = box
            wps = dict(state.waypoints)
            for key in [k for k in self.gizmos if k.handle is Handle.WAYPOINT]:
                if key.id not in wps:
                    self._remove(key)
            for n, (wid, pose) in enumerate(state.waypoints):
                key = GizmoKey.waypoint(wid)
                name = f"/edit/waypoints/w{wid}"
                if key not in self.gizmos:
                    self._gizmo(
                        key, name, pose.position, 0.0, disable_rotations=True, disable_sliders=True
                    )
                    self._marker(key, name, WAYPOINT_COLOR, f"waypoint {n + 1}", heading=False)
                    self.drawn[key] = pose
                elif self.drawn.get(key) != pose and self._place(key, pose.position, 0.0):
                    self.drawn[key] = pose

    def select(self, oid: int | None) -> None:
        """Highlight obstacle `oid` (the GUI's size/yaw fields act on it)."""
        with self._lock:
            for k, h in self.boxes.items():
                h.color = SELECTED_COLOR if k == oid else BOX_COLOR
            self.selected = oid if oid in self.boxes else None
        cb = self.on_select
        if cb is not None and self.selected is not None:
            cb(self.selected)

    def close(self) -> None:
        self.pump.close()
