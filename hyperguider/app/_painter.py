"""One redraw pass: turn a session snapshot into the layers' drawings. Runs only on the draw
thread; every map it draws comes from the snapshot (published by the planner thread), never
from the PlanningWorld the planner thread is changing."""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING

from ..session import SessionSnapshot, Status
from ._preview_layer import preview_done
from ._redraw import Redraw
from ._status import status_text

if TYPE_CHECKING:  # annotations only: the app owns the painter, not the other way round
    from ._app import OperatorApp


class Painter:
    """Draws what a pass's flags ask for from one snapshot, so a view never mixes two."""

    def __init__(self, app: OperatorApp) -> None:
        self.app = app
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
        app = self.app
        session = app.session
        model = session.model
        snap = session.snapshot()
        if Redraw.SCENE in dirty:
            app.path_layer.clear()
            app.preview_layer.clear()
            app.passage_layer.clear()
            app.map_layer.clear()
            app.edit_layer.clear()
            app.scene_layer.draw(session.scene)
            app.robot_layer.load(session.robot, snap.state.start)
            app.controls.terrain_legend.content = app.scene_layer.legend(session.scene)
            app.controls.show_session(session)
            self._draw_lazy_maps(snap)
            dirty |= Redraw.ALL & ~Redraw.SCENE
        if Redraw.STATE in dirty:
            app.edit_layer.sync(snap.state, model.voxel_size)
            app.controls.show_state(snap.state)
            if app.map_layer.show["voxels"]:
                app.map_layer.draw_obstacle_voxels(model, snap.state.obstacles)
        if Redraw.LAYERS in dirty:
            self._draw_lazy_maps(snap)
        if Redraw.RESULT in dirty:
            self.draw_result(snap)
        if Redraw.PREVIEW in dirty:
            preview = app.preview()
            busy = snap.status in (Status.PLANNING, Status.LEARNING)
            if preview is not None and preview[0] == snap.state.version and busy:
                app.path_layer.draw_preview(preview[1], model.voxel_size)
            self._draw_drag_preview(snap)
        if Redraw.WEIGHTS in dirty:
            app.controls.weight_legend.content = app.map_layer.draw_weights(
                model, snap.position_weights
            )
            app.controls.action_legend.content = app.map_layer.draw_actions(
                model, snap.action_weights
            )
        if Redraw.STANDABLE in dirty and app.map_layer.show["standable"]:
            app.map_layer.draw_standable(model.spec, snap.standable.cells)
        if Redraw.PLOTS in dirty:
            app.controls.plots.update(snap.history)
        if dirty & (Redraw.STATUS | Redraw.PROGRESS | Redraw.RESULT):
            self._draw_status(snap)
        if Redraw.SAVED in dirty:
            app.controls.show_saved(app.saved_sessions())
        shown = app.preview_layer.shown
        drawn = None if self.drawn_result is None else self.drawn_result.version
        # A drag just let go whose commit the pump has not sent yet still counts as a drag.
        dragging = bool(app.edit_layer.dragging) or not app.edit_layer.pump.flush(0.0)
        if shown is not None and preview_done(shown, snap, drawn, dragging):
            app.preview_layer.clear()
        app.flush_notices()

    def _draw_drag_preview(self, snap: SessionSnapshot) -> None:
        """The newest drag preview, unless the commit that followed it is already on show."""
        app = self.app
        preview = app.drag_preview()
        shown = app.preview_layer.shown
        if preview is None or (shown is not None and shown.seq >= preview.seq):
            return
        drawn = None if self.drawn_result is None else self.drawn_result.version
        if preview.version < snap.state.version and not app.edit_layer.dragging:
            return  # a late preview of a drag already committed
        if drawn is not None and drawn > preview.version and not app.edit_layer.dragging:
            return
        app.preview_layer.draw(preview, app.session.model.voxel_size)

    def _draw_lazy_maps(self, snap: SessionSnapshot) -> None:
        """Voxels and standable cells are drawn only once the operator turns them on."""
        app = self.app
        model = app.session.model
        if app.map_layer.show["voxels"]:
            if "voxels" not in app.map_layer.handles:
                app.map_layer.draw_voxels(model, model.scene)
            app.map_layer.draw_obstacle_voxels(model, snap.state.obstacles)
        if app.map_layer.show["standable"] and "standable" not in app.map_layer.handles:
            app.map_layer.draw_standable(model.spec, snap.standable.cells)

    def draw_result(self, snap: SessionSnapshot) -> None:
        """The snapshot's result, when it belongs to the edit state on show and is new."""
        app = self.app
        result = snap.result
        # Only a result of the edit state on show is drawn; until then the last one stays.
        if result is None or result.version != snap.state.version or result is self.drawn_result:
            return
        with app.server.atomic():
            app.path_layer.draw_result(result, app.session.model.spec)
            app.robot_layer.set_states(result.states)
            app.controls.set_frames(len(result.states))
        self.drawn_result = result

    def _draw_status(self, snap: SessionSnapshot) -> None:
        controls = self.app.controls
        edit_error, switching = self.app.notes()
        view = status_text(snap, edit_error=edit_error, switching=switching)
        controls.status.content = view.text
        controls.progress.visible = view.busy
        if view.busy:
            controls.progress.value = view.progress
        passage = self.app.passage_layer.update(snap, self.app.session.model)
        if view.summary is not None:
            controls.summary.content = view.summary + (f"  \n{passage}" if passage else "")
        elif controls.summary.content:  # the result was dropped (an edit): so is its line
            controls.summary.content = passage


__all__ = ["Painter"]
