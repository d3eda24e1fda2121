"""The robot as one merged, decimated mesh per moving body, and its poses per state (the
headset draws it so; `joint_permutation` maps the legs' joints onto a URDF's order for any view).

A headset renders at 72–90 fps, so the URDF's ~40 visual meshes (go1: 65k triangles after the
desktop's clustering) become one mesh per body that a joint moves (links joined by fixed
joints are merged into their parent), clustered again on a coarser grid. A local path is then
sent as (states, bodies, 7) poses, and the client only sets matrices.
"""

from __future__ import annotations

import threading

import numpy as np
import trimesh

from ..robot.visuals import load_urdf, simplify_for_display

XR_CELL = 0.008
"""Vertex-clustering cell (m) for the headset's robot meshes."""


def joint_permutation(robot, urdf_joint_names) -> np.ndarray:
    """perm such that cfg = joints.reshape(12)[perm] is in the URDF's actuated-joint order
    (entries -1: a joint the legs don't drive, held at 0)."""
    flat = {
        jn: 3 * i + j for i, leg in enumerate(robot.legs) for j, jn in enumerate(leg.joint_names)
    }
    return np.array([flat.get(n, -1) for n in urdf_joint_names], dtype=np.int64)


_CACHE: dict[str, RobotMeshes] = {}
_CACHE_LOCK = threading.Lock()


def _quat_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices (..., 3, 3)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat().reshape(R.shape[:-2] + (4,))


class RobotMeshes:
    """Per-body meshes (in the body's frame) of one built-in robot, built once per process."""

    def __init__(self, robot) -> None:
        self.robot = robot
        self.urdf, self._lock = load_urdf(robot.urdf_path)
        urdf = self.urdf
        parent_joint = {j.child: j for j in urdf.robot.joints}

        def body_of(link: str) -> str:
            while link in parent_joint and parent_joint[link].type == "fixed":
                link = parent_joint[link].parent
            return link

        graph = urdf.scene.graph
        parts: dict[str, list[trimesh.Trimesh]] = {}
        with self._lock:
            urdf.update_cfg(np.zeros(len(urdf.actuated_joint_names)))
            for node in graph.nodes_geometry:
                _, geom_name = graph.get(node)
                geom = urdf.scene.geometry.get(geom_name)
                if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
                    continue
                link = graph.transforms.parents.get(node)
                body = body_of(link) if link is not None else urdf.base_link
                T, _ = graph.get(frame_to=node, frame_from=body)
                part = geom.copy()
                part.apply_transform(T)
                parts.setdefault(body, []).append(part)
        self.bodies: list[str] = sorted(parts, key=lambda b: (b != urdf.base_link, b))
        self.meshes: list[tuple[np.ndarray, np.ndarray, tuple[int, int, int]]] = []
        for body in self.bodies:
            group = parts[body]
            biggest = max(group, key=lambda m: len(m.faces))
            try:
                color = tuple(int(c) for c in np.asarray(biggest.visual.main_color)[:3])
            except (AttributeError, ValueError):
                color = (160, 160, 170)
            merged = trimesh.util.concatenate(group)
            light = simplify_for_display(merged, cell=XR_CELL, min_faces=0)
            self.meshes.append(
                (
                    np.asarray(light.vertices, np.float32),
                    np.asarray(light.faces, np.uint32),
                    color,
                )
            )
        self.perm = joint_permutation(robot, urdf.actuated_joint_names)

    @property
    def triangles(self) -> int:
        return int(sum(len(f) for _, f, _ in self.meshes))

    def poses(self, states) -> np.ndarray:
        """(len(states), bodies, 7) float32 world poses: position then quaternion (x, y, z, w)."""
        n, b = len(states), len(self.bodies)
        mats = np.zeros((n, b, 4, 4))
        urdf = self.urdf
        with self._lock:
            for i, s in enumerate(states):
                j = np.asarray(s.joints, dtype=float).reshape(-1)
                cfg = np.where(self.perm >= 0, j[np.clip(self.perm, 0, len(j) - 1)], 0.0)
                urdf.update_cfg(cfg)
                trunk = np.eye(4)
                trunk[:3, :3] = np.asarray(s.rotation, dtype=float)
                trunk[:3, 3] = np.asarray(s.position, dtype=float)
                for k, body in enumerate(self.bodies):
                    mats[i, k] = trunk @ urdf.get_transform(
                        frame_to=body, frame_from=urdf.base_link
                    )
        out = np.zeros((n, b, 7), np.float32)
        if n:
            out[..., :3] = mats[..., :3, 3]
            out[..., 3:] = _quat_xyzw(mats[..., :3, :3])
        return out


def robot_meshes(robot) -> RobotMeshes:
    """The cached RobotMeshes of `robot` (built in ≈0.5 s after the URDF's first load)."""
    with _CACHE_LOCK:
        cached = _CACHE.get(str(robot.urdf_path))
        if cached is not None and cached.robot is robot:
            return cached
    meshes = RobotMeshes(robot)
    with _CACHE_LOCK:
        _CACHE[str(robot.urdf_path)] = meshes
    return meshes
