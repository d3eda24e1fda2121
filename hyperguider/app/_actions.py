"""What the operator can do from the panel, and where new things are placed: each action
checks its input and turns into one Session edit (the Session checks the rest)."""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass

import numpy as np
import viser

from ..errors import SessionError
from ..session import Session
from ._edit_layer import EditLayer, finite_vector
from ._layer import Layer
from ._map_layer import MapLayer
from ._passage_layer import PassageLayer
from ._path_layer import PathLayer
from ._redraw import Redraw
from ._robot_layer import RobotLayer


@dataclass(frozen=True)
class ActionLayers:
    """The drawn layers the actions toggle, select in or read the shown path from."""

    map: MapLayer
    path: PathLayer
    passage: PassageLayer
    robot: RobotLayer
    edit: EditLayer


class OperatorActions:
    """The operator's actions, on what they are handed: the current session (it changes when
    the operator switches), the layers, a redraw request, a notice and the draw lock (a
    toggle never lands between a pass's replacing a node and keeping it)."""

    VERBS = (
        "set_layer",
        "toggle_play",
        "learn",
        "iterate",
        "reset_weights",
        "undo",
        "redo",
        "add_box",
        "resize_obstacle",
        "turn_obstacle",
        "remove_obstacle",
        "clear_obstacles",
        "add_waypoint",
        "remove_waypoint",
    )
    """The actions OperatorApp offers as its own methods (the panel, hotkeys and tests)."""

    def __init__(
        self,
        session: Callable[[], Session],
        layers: ActionLayers,
        redraw: Callable[[Redraw], None],
        notify: Callable[..., None],
        draw_lock: Callable[[], AbstractContextManager],
    ) -> None:
        self._session = session
        self.layers = layers
        self.request_redraw = redraw
        self.notify = notify
        self._draw_lock = draw_lock

    @property
    def session(self) -> Session:
        return self._session()

    # ------------------------------------------------------------------ layers and playback
    def set_layer(self, key: Layer | str, visible: bool) -> None:
        """Show or hide one drawn layer (the panel's toggles)."""
        with self._draw_lock():  # never between a pass's replacing a node and keeping it
            self._set_layer(key, visible)

    def _set_layer(self, key: Layer | str, visible: bool) -> None:
        try:
            layer = Layer(key)
        except ValueError:
            raise SessionError(f"unknown layer {key!r}") from None
        if layer in (Layer.VOXELS, Layer.STANDABLE, Layer.WEIGHTS, Layer.ACTIONS):
            self.layers.map.set_visible(layer, visible)
            self.request_redraw(Redraw.LAYERS)
        elif layer is Layer.PRIOR:
            self.layers.map.include_prior = bool(visible)
            self.request_redraw(Redraw.WEIGHTS)
        elif layer in (Layer.GLOBAL, Layer.LOCAL, Layer.FOOTHOLDS):
            self.layers.path.set_visible(layer, visible)
        elif layer is Layer.ROBOT:
            self.layers.robot.set_visible(visible)
        elif layer is Layer.PASSAGE:
            self.layers.passage.set_visible(layer, visible)
        else:
            raise SessionError(f"layer {key!r} has no toggle")

    def toggle_play(self) -> bool:
        self.layers.robot.playing = not self.layers.robot.playing
        return self.layers.robot.playing

    # ------------------------------------------------------------------ planning
    def learn(self, max_iterations: int = 10) -> None:
        self.session.learn(int(max_iterations), wait=False)

    def iterate(self) -> None:
        self.session.learn(1, wait=False)

    def reset_weights(self) -> None:
        self.session.reset_weights()

    def undo(self) -> bool:
        return self.session.undo()

    def redo(self) -> bool:
        return self.session.redo()

    # ------------------------------------------------------------------ placement
    def _in_front_of_camera(self, client: viser.ClientHandle | None) -> np.ndarray:
        """Where the client's view centre ray meets the scene, else the ground below its
        look-at point (or below the middle of start and goal without a client)."""
        session = self.session
        if client is not None:
            try:
                cam = client.camera
                origin = finite_vector(cam.position, 3, "camera position")
                look = finite_vector(cam.look_at, 3, "camera look-at")
            except (AssertionError, SessionError):
                client = None
        if client is not None:
            hit = session.model.scene_hit(origin, look - origin)
            if hit is not None:
                return hit
            xy = look[:2]
        else:
            st = session.state
            xy = (np.asarray(st.start.position[:2]) + np.asarray(st.goal.position[:2])) / 2
        return np.array([xy[0], xy[1], session.model.ground_below(xy)])

    def add_box(self, center=None, size=(0.3, 0.3, 0.3), yaw: float = 0.0, *, client=None) -> int:
        """A virtual obstacle box; without a centre it is put on the ground in front of the
        client's camera (or between start and goal); returns its id."""
        size = finite_vector(size, 3, "box size")
        if center is None:
            ground = self._in_front_of_camera(client)
            center = ground + np.array([0.0, 0.0, size[2] / 2 + 1e-3])
        oid = self.session.add_obstacle(finite_vector(center, 3, "box centre"), size, float(yaw))
        self.layers.edit.selected = oid
        self.notify(
            "Box added", f"box #{oid}: drag its gizmo, resize it in the panel", client=client
        )
        return oid

    def resize_obstacle(self, oid: int, size) -> None:
        self.session.resize_obstacle(int(oid), finite_vector(size, 3, "box size"))

    def turn_obstacle(self, oid: int, yaw: float) -> None:
        box = self.session.state.obstacle(int(oid))
        self.session.move_obstacle(int(oid), box.center, float(finite_vector([yaw], 1, "yaw")[0]))

    def remove_obstacle(self, oid: int) -> None:
        self.session.remove_obstacle(int(oid))

    def clear_obstacles(self) -> None:
        self.session.clear_obstacles()

    def add_waypoint(self, position=None) -> int:
        """A point the path must pass; by default the middle of the global path on show."""
        if position is None:
            pts = self.layers.path.global_points
            if len(pts):
                position = pts[len(pts) // 2]
            else:
                st = self.session.state
                position = (np.asarray(st.start.position) + np.asarray(st.goal.position)) / 2
        return self.session.add_waypoint(finite_vector(position, 3, "waypoint"))

    def remove_waypoint(self, wid: int) -> None:
        self.session.remove_waypoint(int(wid))


__all__ = ["ActionLayers", "OperatorActions"]
