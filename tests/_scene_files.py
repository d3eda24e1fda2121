"""Scene assets the import tests make themselves: a Collada room written the way exporters
write them (node matrices, inches, a -Y-up frame, a door leaf as its own node), and point
clouds sampled from a mesh scene with noise and outliers (PLY, LAS)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

INCH = 0.0254


def box(center, size) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=size)
    m.apply_translation(center)
    return m


def room_parts() -> dict[str, trimesh.Trimesh]:
    """A 4 x 2 m floor, a wall across it at x = 2 with a 0.8 m doorway, and a door leaf
    standing in the doorway (it blocks the way until it is excluded). World frame, metres."""
    return {
        "Floor": box([1.5, 0.0, -0.05], [5.0, 2.0, 0.1]),
        "Wall_South": box([2.0, -0.7, 1.0], [0.1, 0.6, 2.0]),
        "Wall_North": box([2.0, 0.7, 1.0], [0.1, 0.6, 2.0]),
        "Door_Leaf": box([2.0, 0.0, 1.0], [0.06, 0.8, 2.0]),
    }


def to_file_frame(up_axis: str, unit_m: float) -> np.ndarray:
    """The 4x4 taking world metres to a file's coordinates (after its scene graph) when the
    file has `up_axis` up and `unit_m` metres per unit."""
    from hyperguider.scene._placement import up_axis_rotation

    return np.linalg.inv(np.diag([unit_m] * 3 + [1.0]) @ up_axis_rotation(up_axis))


def write_collada(
    path: Path,
    parts: dict[str, trimesh.Trimesh],
    *,
    file_from_world: np.ndarray,
    node_matrix: np.ndarray,
    declared_up: str = "Z_UP",
    declared_unit_m: float = 1.0,
) -> Path:
    """Each part as a node named after it (id 'node<n>', over geometry 'ID<n>'), all
    under one root node 'Model' carrying `node_matrix`; vertices are `file_from_world` applied
    and then the root's inverse, so the file's scene graph brings them back."""
    import collada
    from collada import geometry, material, scene, source

    doc = collada.Collada()
    doc.assetInfo.upaxis = declared_up
    doc.assetInfo.unitmeter = declared_unit_m
    doc.assetInfo.unitname = "inch" if declared_unit_m == INCH else "unit"
    doc.assetInfo.save()
    effect = material.Effect("effect", [], "phong", diffuse=(0.7, 0.7, 0.7))
    mat = material.Material("material", "material", effect)
    doc.effects.append(effect)
    doc.materials.append(mat)
    local_from_world = np.linalg.inv(node_matrix) @ file_from_world
    children = []
    for n, (name, mesh) in enumerate(parts.items()):
        gid = f"ID{n + 10}"
        verts = trimesh.transform_points(mesh.vertices, local_from_world)
        src = source.FloatSource(f"{gid}-v", verts.ravel(), ("X", "Y", "Z"))
        geom = geometry.Geometry(doc, gid, gid, [src])
        inputs = source.InputList()
        inputs.addInput(0, "VERTEX", f"#{gid}-v")
        geom.primitives.append(
            geom.createTriangleSet(np.asarray(mesh.faces).ravel(), inputs, "mat")
        )
        doc.geometries.append(geom)
        node = scene.Node(
            f"node{n}",
            children=[scene.GeometryNode(geom, [scene.MaterialNode("mat", mat, [])])],
            name=name,
        )
        children.append(node)
    root = scene.Node("Model", children=children, transforms=[scene.MatrixTransform(
        np.asarray(node_matrix, dtype=np.float32).ravel())])  # fmt: skip
    sc = scene.Scene("scene", [root])
    doc.scenes.append(sc)
    doc.scene = sc
    doc.write(str(path))
    return path


def sampled_scan(
    meshes: list[trimesh.Trimesh], n: int, *, noise: float, outliers: int, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Points sampled evenly by area from the meshes' up-facing surfaces and walls, with
    Gaussian noise, plus `outliers` stray points in the air; returns (points, is_outlier)."""
    rng = np.random.default_rng(seed)
    mesh = trimesh.util.concatenate(meshes)
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    pts = pts + rng.normal(0.0, noise, pts.shape)
    lo, hi = mesh.bounds
    stray = rng.uniform(lo + [0, 0, 0.3], hi + [0, 0, 1.0], (outliers, 3))
    flags = np.r_[np.zeros(len(pts), bool), np.ones(outliers, bool)]
    return np.vstack([pts, stray]), flags


def write_las(path: Path, points: np.ndarray) -> Path:
    """A LAS 1.4 file (point format 6) of the points at millimetre resolution."""
    import laspy

    header = laspy.LasHeader(point_format=6, version="1.4")
    header.scales = np.array([0.001, 0.001, 0.001])
    header.offsets = np.floor(points.min(axis=0))
    las = laspy.LasData(header)
    las.x, las.y, las.z = points[:, 0], points[:, 1], points[:, 2]
    las.write(str(path))
    return path
