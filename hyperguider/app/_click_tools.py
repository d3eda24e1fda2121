"""Click-to-place: with a tool chosen in the panel, a click on the scene puts the goal, the
start, a waypoint or a box on the surface under the pointer.

The click's ray (viser's `SceneClickEvent`: the camera position and the direction through the
clicked pixel) is cast against the scene with the Session's own ray query (`scene_hit`, the
query the Add box button uses); the edit then goes through the Session's normal edit methods
(validation, undo, replanning). A pose goes at the robot's standing height above the hit and
must be standable there (the planner's own snapping rule, on the cells the planner last
published); a click on nothing, or on a place the robot cannot stand, is refused with the
usual one-line notice and changes nothing.

The scene click callback is registered only while a tool is chosen, so with "none" the canvas
behaves as before (clicks select boxes, drags orbit)."""

from __future__ import annotations

import numpy as np
import viser

from ..errors import SessionError
from ..planning.global_planner import snap_to_standable
from ._edit_layer import finite_vector
from ._hosts import ClickHost

TOOLS = ("none", "goal", "start", "waypoint", "box")
"""What a click on the scene places ("none": nothing, clicks are not even sent)."""
BOX_SIZE = (0.3, 0.3, 0.3)
"""A clicked box's size (the Add box button's; resize it in the panel)."""


class ClickTools:
    """The panel's "click places" selector and the scene click that acts on it."""

    def __init__(self, host: ClickHost, inputs) -> None:
        self.host = host
        self.server: viser.ViserServer = host.server
        self.pick = inputs.dropdown("click places", TOOLS, "none")
        self.pick.on_update(host.guard("click tool", lambda e: self.choose(e.target.value)))
        self.placed = 0
        """Things placed by a click so far (tests read it)."""
        self._on = False

    @property
    def tool(self) -> str:
        return str(self.pick.value)

    def choose(self, tool: str) -> None:
        """Pick the tool (also the hotkeys' way); clicks are listened to only while one is."""
        if tool not in TOOLS:
            raise SessionError(f"unknown click tool {tool!r} (one of {', '.join(TOOLS)})")
        if self.pick.value != tool:
            self.pick.value = tool  # runs this again through on_update
            return
        want = tool != "none"
        if want and not self._on:
            self.server.scene.on_click()(self._clicked)
        elif not want and self._on:
            self.server.scene.remove_click_callback(self._clicked)
        self._on = want

    def _clicked(self, event: viser.SceneClickEvent) -> None:
        # viser's pool thread: one guarded call, errors become the usual notice.
        place = self.host.guard(
            f"place {self.tool}",
            lambda e: self.place(e.ray_origin, e.ray_direction, client=e.client),
        )
        place(event)

    def place(self, origin, direction, tool: str | None = None, *, client=None):
        """Place `tool` (default: the chosen one) where the ray from `origin` along
        `direction` first meets the scene; returns the new id (box, waypoint) or the pose's
        position. SessionError (one line) when the ray hits nothing or the place is refused."""
        tool = self.tool if tool is None else tool
        if tool == "none" or tool not in TOOLS:
            raise SessionError(f"no click tool chosen (one of {', '.join(TOOLS[1:])})")
        o = finite_vector(origin, 3, "click ray origin")
        d = finite_vector(direction, 3, "click ray direction")
        session = self.host.session
        hit = session.model.scene_hit(o, d)
        out: int | np.ndarray
        if hit is None:
            raise SessionError("the click hit no scene geometry")
        if tool == "box":
            lift = [0.0, 0.0, BOX_SIZE[2] / 2 + 1e-3]  # resting on the surface hit
            out = self.host.add_box(center=hit + lift, size=BOX_SIZE, client=client)
        else:
            pos = np.asarray(hit, dtype=float) + [0.0, 0.0, session.robot.standing_height]
            standable = session.snapshot().standable
            if standable is not None:  # the planner's own rule, on its published cells
                snap_to_standable(standable.cells, session.model.spec, pos, what=tool)
            if tool == "goal":
                session.set_goal(pos)
                out = pos
            elif tool == "start":
                session.set_start(pos)
                out = pos
            else:
                out = self.host.add_waypoint(pos)
        self.placed += 1
        self.host.clear_edit_error()
        return out


__all__ = ["TOOLS", "ClickTools"]
