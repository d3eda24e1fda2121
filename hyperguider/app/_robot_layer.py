"""The robot's digital twin: its URDF with the real meshes (ViserUrdf), posed from local-path
states, and a player that walks it along the final local path (play/pause, scrub)."""

from __future__ import annotations

import logging
import threading

import numpy as np
import viser
import viser.transforms as vtf

# The URDF's meshes are loaded (once) and lightened in the core, shared with the MCAP export.
from ..robot.visuals import DISPLAY_CELL as DISPLAY_CELL
from ..robot.visuals import load_urdf as load_urdf
from ..robot.visuals import simplify_for_display as simplify_for_display
from ..view import joint_permutation

log = logging.getLogger(__name__)


class RobotLayer:
    """One ViserUrdf under /robot; `show(state)` poses it; a player thread animates the path."""

    FPS = 25.0

    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        self.robot = None
        self.urdf = None
        self._urdf_lock = threading.Lock()
        self.viser_urdf = None
        self.root = None
        self.perm = np.zeros(0, np.int64)
        self.states: tuple = ()
        self.frame = 0
        self.playing = False
        self.visible = True
        self.on_frame = None
        """Called with the frame index when the player advances (the app moves its slider)."""
        self.mesh_color: tuple[float, float, float] | None = None
        """One RGB (0-1) for all the robot's meshes, drawn plain (no GLB files, no textures:
        what a headless render wants); None draws the URDF's own materials."""
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self._play_loop, name="hyperguider-player", daemon=True
        )
        self._thread.start()

    def load(self, robot, start_pose=None) -> None:
        """Show `robot` (a Quadruped); replaces any robot on show."""
        from viser.extras import ViserUrdf

        urdf, lock = load_urdf(robot.urdf_path)
        with self._lock:
            self.remove()
            self.robot = robot
            self.urdf, self._urdf_lock = urdf, lock
            self.root = self.server.scene.add_frame("/robot", show_axes=False, visible=self.visible)
            with lock:
                self.viser_urdf = ViserUrdf(
                    self.server, urdf, root_node_name="/robot", mesh_color_override=self.mesh_color
                )
            self.perm = joint_permutation(robot, self.viser_urdf.get_actuated_joint_names())
            if start_pose is not None:
                self.root.position = np.asarray(start_pose.position, dtype=float)
                self.root.wxyz = vtf.SO3.from_z_radians(start_pose.yaw).wxyz
                self._set_joints(self._nominal_joints())

    def _nominal_joints(self) -> np.ndarray:
        robot = self.robot
        for attr in ("nominal_joints", "standing_joints"):
            q = getattr(robot, attr, None)
            if q is not None:
                try:
                    return np.asarray(q, dtype=float).reshape(12)
                except ValueError:
                    pass
        return np.zeros(12)

    def remove(self) -> None:
        with self._lock:
            if self.root is not None:  # the URDF's frames and meshes are its children
                self.root.remove()
            self.viser_urdf = None
            self.root = None
            self.states = ()
            self.frame = 0

    def _set_joints(self, joints: np.ndarray) -> None:
        j = np.asarray(joints, dtype=float).reshape(-1)
        cfg = np.where(self.perm >= 0, j[np.clip(self.perm, 0, len(j) - 1)], 0.0)
        with self._urdf_lock:
            self.viser_urdf.update_cfg(cfg)

    def set_states(self, states) -> None:
        """A new local path to animate; shows its last state (the goal) until played."""
        with self._lock:
            self.states = tuple(states)
            self.frame = max(0, len(self.states) - 1) if not self.playing else 0
            if self.states:
                self.show(self.frame)

    def show(self, frame: int) -> None:
        """Pose the twin at local-path state `frame` (clamped), in one atomic scene update."""
        with self._lock:
            if self.viser_urdf is None or not self.states:
                return
            k = int(np.clip(int(frame), 0, len(self.states) - 1))
            s = self.states[k]
            self.frame = k
            with self.server.atomic():
                self.root.position = np.asarray(s.position, dtype=float)
                self.root.wxyz = vtf.SO3.from_matrix(np.asarray(s.rotation, dtype=float)).wxyz
                self._set_joints(np.asarray(s.joints))

    def set_visible(self, visible: bool) -> None:
        self.visible = bool(visible)
        with self._lock:
            if self.root is not None:
                self.root.visible = self.visible

    def _play_loop(self) -> None:
        while not self._stop.wait(1.0 / self.FPS):
            if not self.playing:
                continue
            try:
                with self._lock:
                    n = len(self.states)
                    if n == 0:
                        continue
                    k = (self.frame + 1) % n
                cb = self.on_frame
                if cb is not None:
                    cb(k)  # the app moves its slider, whose callback shows the frame
                else:
                    self.show(k)
            except Exception:  # the player must survive a removed scene node
                log.exception("robot player step failed")

    def close(self) -> None:
        self._stop.set()
