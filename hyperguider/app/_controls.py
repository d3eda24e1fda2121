"""The GUI panel (shared by every browser on the server): status line, progress, plots, the
planning buttons, obstacle and waypoint editing, layer toggles, the robot player, and the
session/scene/robot/export controls; the click tools (`_click_tools.py`), the upload button
(`_upload.py`), the hotkeys (`_hotkeys.py`) and the floating plots window. Callbacks only
translate to OperatorApp calls."""

from __future__ import annotations

import math

import numpy as np
import viser

from ..robot import list_robots
from ..scene import list_scenes
from ._click_tools import ClickTools
from ._hosts import PanelHost
from ._hotkeys import Hotkeys, hotkey_help
from ._inputs import GuiInputs
from ._plots import PlotsPanel
from ._upload import Uploads

_NONE = "(none)"


class Controls:
    def __init__(self, host: PanelHost) -> None:
        self.host = host
        gui: viser.GuiApi = host.server.gui
        self.gui = gui
        self.inputs = inp = GuiInputs(host.server)  # every input element is made (checked) here
        gui.configure_theme(control_width="medium", dark_mode=False, show_logo=False)
        g = host.guard

        with gui.add_folder("Status"):
            self.status = gui.add_markdown("**idle**")
            self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
            self.summary = gui.add_markdown("")

        with gui.add_folder("Plan"):
            self.max_iter = inp.number("max iterations", 10, min=1, max=100, step=1)
            self.learn = inp.button("Learn (iterate to convergence)", icon=viser.Icon.SCHOOL)
            self.iterate = inp.button("One iteration", icon=viser.Icon.PLAYER_TRACK_NEXT)
            self.reset = inp.button("Reset weights", icon=viser.Icon.ERASER)
            self.undo_redo = inp.button_group("history", ("Undo", "Redo"))
            self.simulate = inp.button("Simulate (MuJoCo physics)", icon=viser.Icon.PLAYER_PLAY)
            self.sim_progress = gui.add_progress_bar(0.0, visible=False, animated=True)
            self.sim_result = gui.add_markdown("")
        self.simulate.on_click(g("simulate", lambda e: host.simulate(e.client)))
        self.learn.on_click(g("learn", lambda e: host.learn(_int(self.max_iter.value, 10))))
        self.iterate.on_click(g("one iteration", lambda e: host.iterate()))
        self.reset.on_click(g("reset weights", lambda e: host.reset_weights()))
        self.undo_redo.on_click(
            g("undo/redo", lambda e: host.undo() if e.target.value == "Undo" else host.redo())
        )

        with gui.add_folder("Obstacles and waypoints"):
            self.add_box = inp.button("Add box", icon=viser.Icon.BOX)
            self.clear_boxes = inp.button("Clear obstacles", icon=viser.Icon.TRASH)
            self.box_pick = inp.dropdown("box", (_NONE,))
            self.box_size = inp.vector3(
                "size (m)", (0.3, 0.3, 0.3), min=(0.01,) * 3, max=(20.0,) * 3, step=0.01
            )
            self.box_yaw = inp.number("yaw (deg)", 0.0, min=-360.0, max=360.0, step=1.0)
            self.box_delete = inp.button("Delete box", icon=viser.Icon.X)
            self.box_list = gui.add_markdown("no boxes")
            self.add_wp = inp.button("Add waypoint", icon=viser.Icon.MAP_PIN)
            self.wp_pick = inp.dropdown("waypoint", (_NONE,))
            self.wp_delete = inp.button("Delete waypoint", icon=viser.Icon.X)
            self.click = ClickTools(host, inp)
        self.add_box.on_click(g("add box", lambda e: host.add_box(client=e.client)))
        self.clear_boxes.on_click(g("clear obstacles", lambda e: host.clear_obstacles()))
        self.box_pick.on_update(g("select box", lambda e: self._picked_box()))
        self.box_size.on_update(g("resize box", lambda e: self._resize_box(e)))
        self.box_yaw.on_update(g("turn box", lambda e: self._turn_box(e)))
        self.box_delete.on_click(g("delete box", lambda e: self._delete_box()))
        self.add_wp.on_click(g("add waypoint", lambda e: host.add_waypoint()))
        self.wp_delete.on_click(g("delete waypoint", lambda e: self._delete_waypoint()))

        with gui.add_folder("Layers"):
            self.toggles = {
                "voxels": inp.checkbox("voxel map", False),
                "standable": inp.checkbox("standable cells", False),
                "weights": inp.checkbox("positional weights", True),
                "prior": inp.checkbox("…include terrain prior", False),
                "actions": inp.checkbox("action weights", True),
                "global": inp.checkbox("global path", True),
                "local": inp.checkbox("local path (trunk poses)", True),
                "footholds": inp.checkbox("footholds", True),
                "robot": inp.checkbox("robot", True),
                "passage": inp.checkbox("narrowest passage", True),
            }
            self.cut = gui.add_slider("cut above (m)", 0.0, 3.0, 0.05, 3.0)
            self.weight_legend = gui.add_html("")
            self.action_legend = gui.add_html("")
            self.terrain_legend = gui.add_html("")
        for key, box in self.toggles.items():
            box.on_update(
                g(f"toggle {key}", lambda e, key=key: host.set_layer(key, bool(e.target.value)))
            )

        self.cut.on_update(g("cut", lambda e: host.scene_layer.slide_cut(e.target.value)))

        with gui.add_folder("Robot"):
            self.play = inp.button("Play / pause", icon=viser.Icon.PLAYER_PLAY)
            self.frame = inp.slider("state", min=0, max=1, step=1, initial=0)
        self.play.on_click(g("play", lambda e: host.toggle_play()))
        self.frame.on_update(g("scrub", lambda e: host.robot_layer.show(_int(e.target.value, 0))))

        # A floating window (viser's add_panel): the plots stay in view while the operator
        # works in the folders, and can be moved, docked or minimised.
        self.side = gui.add_panel()
        with self.side.add_tab("Learning plots", viser.Icon.CHART_LINE):
            self.plots = PlotsPanel(gui)
        with self.side.add_tab("Keys", viser.Icon.KEYBOARD):
            self.keys_help = gui.add_markdown(hotkey_help())
        # Bottom left, clear of the main panel (top right, ~320 px wide) and of the scene's
        # middle: at 280 px it leaves the panel's buttons clickable down to a 640 px page.
        self.side.float(x=15, y=-15, width=280, height=260)

        with gui.add_folder("Session", expand_by_default=False):
            self.scene_pick = inp.dropdown(
                "scene", tuple(n for n, _ in list_scenes()) or ("stairs10",)
            )
            self.robot_pick = inp.dropdown(
                "robot", ("(scene default)", *(n for n, _ in list_robots()))
            )
            self.voxel = inp.number("voxel size (m)", 0.05, min=0.01, max=0.5, step=0.005)
            self.rebuild = inp.button("Load scene / robot / voxel size", icon=viser.Icon.REFRESH)
            self.save = inp.button("Save session", icon=viser.Icon.DEVICE_FLOPPY)
            self.load_pick = inp.dropdown("saved", (_NONE,))
            self.load = inp.button("Load saved session", icon=viser.Icon.FOLDER_OPEN)
            self.shot = inp.button("Screenshot (PNG)", icon=viser.Icon.CAMERA)
            self.html = inp.button("Export HTML", icon=viser.Icon.FILE_CODE)
            self.path = inp.button("Export path (JSON)", icon=viser.Icon.ROUTE)
            self.mcap = inp.button("Export for Foxglove (MCAP)", icon=viser.Icon.MOVIE)
            self.uploads = Uploads(host, inp)
        self.rebuild.on_click(g("switch scene", lambda e: self._rebuild()))
        self.save.on_click(g("save session", lambda e: self._save(e)))
        self.load.on_click(g("load session", lambda e: self._load()))
        self.shot.on_click(g("screenshot", lambda e: host.screenshot(e.client)))
        self.html.on_click(g("export HTML", lambda e: host.export_html(e.client)))
        self.path.on_click(g("export path", lambda e: host.export_path(e.client)))
        self.mcap.on_click(g("export MCAP", lambda e: host.export_path(e.client, ".mcap")))
        self.hotkeys = Hotkeys(host, self)

    # ------------------------------------------------------------------ callbacks
    def _picked(self, handle) -> int | None:
        v = handle.value
        if v == _NONE or not isinstance(v, str) or not v.startswith("#"):
            return None
        try:
            return int(v[1:].split()[0])
        except ValueError:
            return None

    def _picked_box(self) -> None:
        oid = self._picked(self.box_pick)
        if oid is not None:
            self.host.edit_layer.select(oid)

    def _resize_box(self, e) -> None:
        oid = self._picked(self.box_pick)
        if oid is not None and e.client is not None:
            self.host.resize_obstacle(oid, self.box_size.value)

    def _turn_box(self, e) -> None:
        oid = self._picked(self.box_pick)
        if oid is not None and e.client is not None:
            self.host.turn_obstacle(oid, math.radians(float(self.box_yaw.value)))

    def _delete_box(self) -> None:
        oid = self._picked(self.box_pick)
        if oid is not None:
            self.host.remove_obstacle(oid)

    def _delete_waypoint(self) -> None:
        wid = self._picked(self.wp_pick)
        if wid is not None:
            self.host.remove_waypoint(wid)

    def _rebuild(self) -> None:
        robot = self.robot_pick.value  # both values are among the options (GuiInputs)
        current = self.host.session.scene
        picked = self.scene_pick.value
        self.host.switch(
            scene=current if picked == current.name else picked,
            robot=None if robot.startswith("(") else robot,
            voxel_size=float(self.voxel.value),
        )

    def _save(self, e) -> None:
        path = self.host.save()
        self.host.notify("Session saved", str(path), client=e.client)

    def _load(self) -> None:
        v = self.load_pick.value
        if v != _NONE:
            self.host.load(self.host.export_dir / v)

    # ------------------------------------------------------------------ app → GUI
    def show_selected(self, oid: int) -> None:
        box = self.host.session.state.obstacle(oid)
        label = f"#{oid}"
        for opt in self.box_pick.options:
            if opt.startswith(label + " ") or opt == label:
                self.box_pick.value = opt
        self.box_size.value = tuple(round(float(v), 3) for v in box.size)
        self.box_yaw.value = round(math.degrees(box.yaw), 1)

    def show_state(self, state) -> None:
        boxes = [
            f"#{oid} ({b.center[0]:.2f}, {b.center[1]:.2f}, {b.center[2]:.2f})"
            for oid, b in state.obstacles
        ]
        options = tuple(boxes) or (_NONE,)
        if tuple(self.box_pick.options) != options:
            keep = self.box_pick.value
            self.box_pick.options = options
            ids = [o.split()[0] for o in options]
            if isinstance(keep, str) and keep.split()[0] in ids:
                self.box_pick.value = options[ids.index(keep.split()[0])]
        self.box_list.content = (
            "\n".join(
                f"- box #{oid}: {b.size[0]:.2f}×{b.size[1]:.2f}×{b.size[2]:.2f} m at "
                f"({b.center[0]:.2f}, {b.center[1]:.2f}, {b.center[2]:.2f}), "
                f"yaw {math.degrees(b.yaw):.0f}°"
                for oid, b in state.obstacles
            )
            or "no boxes"
        )
        wps = tuple(
            f"#{wid} ({p.position[0]:.2f}, {p.position[1]:.2f})" for wid, p in state.waypoints
        ) or (_NONE,)
        if tuple(self.wp_pick.options) != wps:
            self.wp_pick.options = wps

    def show_saved(self, names: list[str]) -> None:
        options = tuple(names) or (_NONE,)
        if tuple(self.load_pick.options) != options:
            self.load_pick.options = options

    def show_session(self, session) -> None:
        names = tuple(self.scene_pick.options)
        if session.scene.name not in names:
            self.scene_pick.options = (*names, session.scene.name)
        self.scene_pick.value = session.scene.name
        if session.robot.name in self.robot_pick.options:
            self.robot_pick.value = session.robot.name
        self.voxel.value = float(session.model.voxel_size)
        self.cut.min, self.cut.max, self.cut.value = self.host.scene_layer.slider_range()

    def set_frames(self, n: int) -> None:
        self.frame.max = max(1, n - 1)
        self.frame.value = max(0, n - 1)


def _int(value, default: int) -> int:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return default
    return int(v) if np.isfinite(v) else default
