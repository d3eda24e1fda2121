"""One redraw pass: turn a session snapshot into the layers' drawings. Runs only on the draw
thread; every map it draws comes from the snapshot (published by the planner thread), never
from the PlanningWorld the planner thread is changing."""

from __future__ import annotations

import threading
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..session import PreviewReady, Session, SessionSnapshot, Status
from ._preview_layer import preview_done
from ._redraw import Redraw
from ._status import status_text

if TYPE_CHECKING:  # annotations only: the app builds these and hands them in
    from ._controls import Controls
    from ._edit_layer import EditLayer
    from ._map_layer import MapLayer
    from ._passage_layer import PassageLayer
    from ._path_layer import PathLayer
    from ._preview_layer import PreviewLayer
    from ._robot_layer import RobotLayer
    from ._scene_layer import SceneLayer


@dataclass(frozen=True)
class Layers:
    """The drawn layers a pass paints into (built by the app, on its viser server)."""

    scene: SceneLayer
    map: MapLayer
    path: PathLayer
    preview: PreviewLayer
    passage: PassageLayer
    robot: RobotLayer
    edit: EditLayer


@dataclass(frozen=True)
class PaintSources:
    """What a pass reads besides the layers and controls, handed in as callables (not the
    app): the session on show and the app's own news for the panel."""

    session: Callable[[], Session]
    preview: Callable[[], tuple[int, Any] | None]
    """(version, points) of the running iteration's latest global plan, or None."""
    drag_preview: Callable[[], PreviewReady | None]
    notes: Callable[[], tuple[str, bool]]
    """(last refused edit, whether a session is being loaded)."""
    flush_notices: Callable[[], None]
    saved_sessions: Callable[[], list[str]]
    atomic: Callable[[], AbstractContextManager[Any]]
    """The viser server's `atomic()`: a result's path, robot and slider change as one."""


class Painter:
    """Draws what a pass's flags ask for from one snapshot, so a view never mixes two."""

    def __init__(self, layers: Layers, controls: Controls, sources: PaintSources) -> None:
        self.layers = layers
        self.controls = controls
        self.sources = sources
        self.drawn_result = None
        """The PlanResult on show (None until one is drawn)."""
        self.lock = threading.RLock()
        """Held for a whole pass, and by a panel toggle that shows or hides drawn nodes, so that
        no thread sets `visible` on a handle another pass has just replaced."""

    def reset(self) -> None:
        """A new session: nothing of it is on show yet."""
        self.drawn_result = None

    def draw(self, dirty: Redraw) -> None:
        with self.lock:
            self._draw(dirty)

    def _draw(self, dirty: Redraw) -> None:
        layers, controls, src = self.layers, self.controls, self.sources
        session = src.session()
        model = session.model
        snap = session.snapshot()
        if Redraw.SCENE in dirty:
            layers.path.clear()
            layers.preview.clear()
            layers.passage.clear()
            layers.map.clear()
            layers.edit.clear()
            layers.scene.draw(session.scene)
            layers.robot.load(session.robot, snap.state.start)
            controls.terrain_legend.content = layers.scene.legend(session.scene)
            controls.show_session(session)
            self._draw_lazy_maps(snap)
            dirty |= Redraw.ALL & ~Redraw.SCENE
        if Redraw.STATE in dirty:
            layers.edit.sync(snap.state, model.voxel_size)
            controls.show_state(snap.state)
            if layers.map.show["voxels"]:
                layers.map.draw_obstacle_voxels(model, snap.state.obstacles)
        if Redraw.LAYERS in dirty:
            self._draw_lazy_maps(snap)
        if Redraw.RESULT in dirty:
            self.draw_result(snap)
        if Redraw.PREVIEW in dirty:
            preview = src.preview()
            busy = snap.status in (Status.PLANNING, Status.LEARNING)
            if preview is not None and preview[0] == snap.state.version and busy:
                layers.path.draw_preview(preview[1], model.voxel_size)
            self._draw_drag_preview(snap)
        if Redraw.WEIGHTS in dirty:
            controls.weight_legend.content = layers.map.draw_weights(model, snap.position_weights)
            controls.action_legend.content = layers.map.draw_actions(model, snap.action_weights)
        if Redraw.STANDABLE in dirty and layers.map.show["standable"]:
            layers.map.draw_standable(model.spec, snap.standable.cells)
        if Redraw.PLOTS in dirty:
            controls.plots.update(snap.history)
        if dirty & (Redraw.STATUS | Redraw.PROGRESS | Redraw.RESULT):
            self._draw_status(snap)
        if Redraw.SAVED in dirty:
            controls.show_saved(src.saved_sessions())
        shown = layers.preview.shown
        drawn = None if self.drawn_result is None else self.drawn_result.version
        dragging = layers.edit.busy()
        if shown is not None and preview_done(shown, snap, drawn, dragging):
            layers.preview.clear()
        src.flush_notices()

    def _draw_drag_preview(self, snap: SessionSnapshot) -> None:
        """The newest drag preview, unless the commit that followed it is already on show."""
        layers, src = self.layers, self.sources
        preview = src.drag_preview()
        shown = layers.preview.shown
        if preview is None or (shown is not None and shown.seq >= preview.seq):
            return
        drawn = None if self.drawn_result is None else self.drawn_result.version
        if preview.version < snap.state.version and not layers.edit.dragging:
            return  # a late preview of a drag already committed
        if drawn is not None and drawn > preview.version and not layers.edit.dragging:
            return
        layers.preview.draw(preview, src.session().model.voxel_size)

    def _draw_lazy_maps(self, snap: SessionSnapshot) -> None:
        """Voxels and standable cells are drawn only once the operator turns them on."""
        layers, src = self.layers, self.sources
        model = src.session().model
        if layers.map.show["voxels"]:
            if "voxels" not in layers.map.handles:
                layers.map.draw_voxels(model, model.scene)
            layers.map.draw_obstacle_voxels(model, snap.state.obstacles)
        if layers.map.show["standable"] and "standable" not in layers.map.handles:
            layers.map.draw_standable(model.spec, snap.standable.cells)

    def draw_result(self, snap: SessionSnapshot) -> None:
        """The snapshot's result, when it belongs to the edit state on show and is new."""
        layers, src = self.layers, self.sources
        result = snap.result
        # Only a result of the edit state on show is drawn; until then the last one stays.
        if result is None or result.version != snap.state.version or result is self.drawn_result:
            return
        with src.atomic():
            layers.path.draw_result(result, src.session().model.spec)
            layers.robot.set_states(result.states)
            self.controls.set_frames(len(result.states))
        self.drawn_result = result

    def _draw_status(self, snap: SessionSnapshot) -> None:
        controls = self.controls
        edit_error, switching = self.sources.notes()
        view = status_text(snap, edit_error=edit_error, switching=switching)
        controls.status.content = view.text
        controls.progress.visible = view.busy
        if view.busy:
            controls.progress.value = view.progress
        passage = self.layers.passage.update(snap, self.sources.session().model)
        if view.summary is not None:
            controls.summary.content = view.summary + (f"  \n{passage}" if passage else "")
        elif controls.summary.content:  # the result was dropped (an edit): so is its line
            controls.summary.content = passage


__all__ = ["Layers", "PaintSources", "Painter"]
