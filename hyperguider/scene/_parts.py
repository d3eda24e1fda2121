"""A mesh file as named parts, so that a scene can keep or leave out some of them.

A part is one piece of geometry placed by the file's scene graph, known by every name on its
way there: the names (and ids) of the nodes above it and the name of its geometry. Collada is
read with pycollada directly, because trimesh's reader keeps only geometry ids and drops the
node names a modelling tool shows (a SketchUp door is the node "Door_Leaf" over geometry
"ID1234"). glTF, OBJ (objects and groups) and the rest come through trimesh's scene graph.
"""

from __future__ import annotations

import fnmatch
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh


@dataclass(frozen=True, eq=False)
class Part:
    """One placed piece of a mesh file."""

    path: str
    """Its names from the root down, joined by '/': what scene-info lists."""
    names: tuple[str, ...]
    """Every name a pattern may match: node names and ids, then the geometry's."""
    vertices: np.ndarray
    """(V, 3) float64 in the file's frame after its scene graph."""
    faces: np.ndarray
    """(T, 3) int64 indices into `vertices` (as the file shares them: a 1M-triangle building
    then needs no vertex merge, which cost ~3.5 s)."""

    @property
    def triangles(self) -> np.ndarray:
        """(T, 3, 3) float64 corners."""
        return self.vertices[self.faces]


@dataclass(frozen=True)
class FileInfo:
    """What a file declares about itself (reported, never applied: see _placement)."""

    unit_m: float | None = None
    """Metres per file unit (Collada <unit meter=...>), if declared."""
    up_axis: str | None = None
    """Declared up axis ("y" for Collada Y_UP and for every glTF), if any."""


def load_parts(file: Path) -> list[Part]:
    """Every part of a mesh file, with its scene-graph transform applied."""
    if file.suffix.lower() == ".dae":
        return _collada_parts(file)
    loaded = trimesh.load(
        file, force="scene", process=False, split_objects=True, split_groups=True,
        group_material=False,
    )  # fmt: skip
    parents = loaded.graph.transforms.parents
    parts = []
    for node in loaded.graph.nodes_geometry:
        matrix, geom_name = loaded.graph[node]
        geom = loaded.geometry.get(geom_name)
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        chain = [node]
        while parents.get(chain[-1]) not in (None, loaded.graph.base_frame):
            chain.append(parents[chain[-1]])
        chain.reverse()
        vertices = trimesh.transform_points(np.asarray(geom.vertices, np.float64), matrix)
        names = tuple(dict.fromkeys([*chain, str(geom_name)]))
        faces = np.asarray(geom.faces, np.int64).reshape(-1, 3)
        parts.append(Part("/".join(names), names, vertices, faces))
    return parts


def _collada_parts(file: Path) -> list[Part]:
    import collada

    doc = collada.Collada(
        str(file), ignore=[collada.common.DaeUnsupportedError, collada.common.DaeBrokenRefError]
    )
    parts: list[Part] = []
    if doc.scene is None:
        return parts

    def walk(node, matrix: np.ndarray, names: tuple[str, ...]) -> None:
        if isinstance(node, collada.scene.GeometryNode):
            geom = node.geometry
            gnames = tuple(v for v in (geom.name, geom.id) if v)
            verts, faces, base = [], [], 0
            for prim in geom.primitives:
                if isinstance(prim, collada.polylist.Polylist | collada.polygons.Polygons):
                    prim = prim.triangleset()
                if isinstance(prim, collada.triangleset.TriangleSet) and prim.vertex is not None:
                    v = np.asarray(prim.vertex, np.float64).reshape(-1, 3)
                    verts.append(v)
                    faces.append(np.asarray(prim.vertex_index, np.int64).reshape(-1, 3) + base)
                    base += len(v)
            if faces:
                v = trimesh.transform_points(np.concatenate(verts), matrix)
                allnames = tuple(dict.fromkeys(names + gnames))
                parts.append(Part("/".join(allnames), allnames, v, np.concatenate(faces)))
        elif isinstance(node, collada.scene.NodeNode):
            walk(node.node, matrix, names)
        elif isinstance(node, collada.scene.Node):
            own = tuple(v for v in (getattr(node, "name", None), node.id) if v)
            m = matrix @ np.asarray(node.matrix, dtype=np.float64)
            for child in node.children or ():
                walk(child, m, tuple(dict.fromkeys(names + own)))

    for node in doc.scene.nodes:
        walk(node, np.eye(4), ())
    return parts


def select(parts: list[Part], include, exclude) -> tuple[list[Part], list[str]]:
    """Parts kept by the glob patterns (case-sensitive, on any of a part's names): those that
    match an `include` pattern (all when include is None), minus those matching `exclude`.
    Also returns the patterns that matched no part (most likely typos)."""
    unused = []

    def matches(part: Part, pattern: str) -> bool:
        return any(fnmatch.fnmatchcase(n, pattern) for n in part.names)

    for pattern in [*(include or ()), *exclude]:
        if not any(matches(p, pattern) for p in parts):
            unused.append(pattern)
    kept = [
        p
        for p in parts
        if (include is None or any(matches(p, q) for q in include))
        and not any(matches(p, q) for q in exclude)
    ]
    return kept, unused


_UNIT = re.compile(rb"<unit\b[^>]*\bmeter\s*=\s*[\"']([0-9.eE+-]+)[\"']")
_UP = re.compile(rb"<up_axis>\s*([XYZ])_UP\s*</up_axis>")


def file_info(file: Path) -> FileInfo:
    """The unit and up axis a file declares (Collada's <asset>; glTF is y-up by its spec)."""
    suffix = file.suffix.lower()
    if suffix in (".gltf", ".glb"):
        return FileInfo(unit_m=1.0, up_axis="y")
    if suffix != ".dae":
        return FileInfo()
    with open(file, "rb") as f:
        head = f.read(65536)
    unit = _UNIT.search(head)
    up = _UP.search(head)
    try:
        unit_m = float(unit.group(1)) if unit else None
    except ValueError:
        unit_m = None
    return FileInfo(unit_m, up.group(1).decode().lower() if up else None)


__all__ = ["FileInfo", "Part", "file_info", "load_parts", "select"]
