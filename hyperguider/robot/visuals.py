"""The robot's visual meshes (the URDF's `<visual>` geometry) for drawing it: loaded once per
URDF with yourdfpy, lightened by vertex clustering, and grouped per link for formats that pose
each link on its own (the viser twin, the Foxglove MCAP export). No UI imports."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import numpy as np

from hyperguider.errors import RobotError

_URDF_CACHE: dict[str, object] = {}
_URDF_LOCKS: dict[str, threading.Lock] = {}
_CACHE_LOCK = threading.Lock()

DISPLAY_CELL = 0.004
"""Vertex-clustering cell (m) for the robot's display meshes: go1's Collada meshes hold 685k
triangles, which software WebGL renders at ~10 s a frame; clustered they keep their shape."""


def load_urdf(path: str | os.PathLike[str]):
    """The yourdfpy URDF at `path` with its (lightened) meshes, loaded once per process (≈2.4 s
    for go1's Collada meshes). Returns (urdf, lock): yourdfpy mutates the URDF on update_cfg,
    so every pose update holds the lock."""
    import yourdfpy

    from hyperguider.robot._catalog import package_share_dir

    path = Path(path)
    key = str(path.resolve())
    with _CACHE_LOCK:
        lock = _URDF_LOCKS.setdefault(key, threading.Lock())
    with lock:
        if key not in _URDF_CACHE:

            def handler(fname: str) -> str:
                if fname.startswith("package://"):
                    return str(package_share_dir() / fname[len("package://") :])
                return yourdfpy.filename_handler_magic(fname, dir=path.parent)

            try:
                urdf = yourdfpy.URDF.load(
                    str(path), filename_handler=handler, load_meshes=True, build_scene_graph=True
                )
                if urdf.scene is not None:
                    for name, geom in list(urdf.scene.geometry.items()):
                        urdf.scene.geometry[name] = simplify_for_display(geom)
                _URDF_CACHE[key] = urdf
            except Exception as exc:  # yourdfpy raises many kinds on a broken file
                raise RobotError(f"cannot load the meshes of the robot in {path}: {exc}") from exc
    return _URDF_CACHE[key], lock


def simplify_for_display(mesh, cell: float = DISPLAY_CELL, min_faces: int = 4000):
    """A lighter copy of a trimesh for drawing (vertex clustering, one colour per mesh)."""
    import trimesh

    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) < min_faces:
        return mesh
    v = np.asarray(mesh.vertices, dtype=float)
    f = np.asarray(mesh.faces, dtype=np.int64)
    keys = np.floor(v / cell).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    centres = np.zeros((len(counts), 3))
    np.add.at(centres, inverse, v)
    centres /= counts[:, None]
    nf = inverse[f]
    ok = (nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 0] != nf[:, 2])
    nf = np.unique(np.sort(nf[ok], axis=1), axis=0, return_index=True)[1]
    faces = inverse[f][ok][np.sort(nf)]
    try:
        color = np.asarray(mesh.visual.main_color, dtype=np.uint8)
    except (AttributeError, ValueError):
        color = np.array([160, 160, 170, 255], np.uint8)
    out = trimesh.Trimesh(centres, faces, process=False)
    out.visual.face_colors = np.tile(color, (len(faces), 1))
    return out


def link_meshes(path: str | os.PathLike[str]) -> dict[str, object]:
    """link name → one trimesh of all its visual geometry in the link's own frame (links
    without visuals are left out)."""
    import trimesh

    urdf, lock = load_urdf(path)
    with lock:
        scene = urdf.scene
        if scene is None:
            return {}
        graph = scene.graph
        parts: dict[str, list] = {}
        for node in graph.nodes_geometry:
            link = graph.transforms.parents.get(node)
            if link is None:
                continue
            T, geom_name = graph.get(frame_to=node, frame_from=link)
            geom = scene.geometry.get(geom_name)
            if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
                continue
            mesh = geom.copy()
            mesh.apply_transform(T)
            parts.setdefault(link, []).append(mesh)
    return {
        link: (ms[0] if len(ms) == 1 else trimesh.util.concatenate(ms))
        for link, ms in parts.items()
    }
