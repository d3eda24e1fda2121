"""The independent validator's own copy of a scene: read from the scene's TOML with tomllib and
built from its primitives (coal boxes and convex solids) and mesh files (trimesh), sharing no
code with the planner's scene loader.

Two views of the same world: `solids` (closed primitives and mesh triangle soups) give
penetration depths for the collision rules, and `floor` (every face within `max_slope_deg` of
horizontal, as one triangle tree) is what a foot may stand on. Supported entries: the ground
slab with gaps, `box`, `stairs`, `ramp`, `mesh` (without `include`/`exclude`); `rubble` and
`scan` entries are refused with a one-line error (their geometry is the planner's random draw
or point-cloud filter, which an outside check cannot rebuild).
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import coal
import numpy as np
import trimesh
from scipy.spatial.transform import Rotation


def bvh(vertices: np.ndarray, faces: np.ndarray) -> coal.BVHModelOBBRSS:
    """A coal triangle tree (a surface: depths are measured against its faces)."""
    m = coal.BVHModelOBBRSS()
    v = np.ascontiguousarray(vertices, dtype=float)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    m.beginModel(len(f), len(v))
    m.addVertices(v)
    m.addTriangles(f)
    m.endModel()
    return m


def convex(points: np.ndarray):
    """A coal convex solid: the hull of `points`."""
    hull = trimesh.Trimesh(vertices=np.asarray(points, float)).convex_hull
    m = bvh(hull.vertices, hull.faces)
    m.buildConvexRepresentation(False)
    return m.convex


@dataclass
class Solid:
    name: str
    shape: object
    transform: coal.Transform3s
    lo: np.ndarray
    """World AABB, for a cheap broad phase."""
    hi: np.ndarray


@dataclass
class ValidatorScene:
    solids: list[Solid] = field(default_factory=list)
    meshes: list[trimesh.Trimesh] = field(default_factory=list)
    """The same geometry as triangles, world frame (source of `floor`)."""
    max_slope_deg: float = 30.0
    floor: coal.BVHModelOBBRSS | None = None

    def add(self, name: str, shape, R: np.ndarray, t: np.ndarray, mesh: trimesh.Trimesh) -> None:
        lo, hi = mesh.bounds
        self.solids.append(Solid(name, shape, coal.Transform3s(R, t), lo, hi))
        self.meshes.append(mesh)
        self.floor = None

    def add_box(self, name: str, center: Sequence[float], size: Sequence[float], yaw: float):
        R = Rotation.from_euler("z", yaw).as_matrix()
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, center
        mesh = trimesh.creation.box(extents=np.asarray(size, float), transform=T)
        self.add(name, coal.Box(*np.asarray(size, float)), R, np.asarray(center, float), mesh)

    def add_triangles(self, name: str, vertices: np.ndarray, faces: np.ndarray) -> None:
        mesh = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces), process=False)
        self.add(name, bvh(mesh.vertices, mesh.faces), np.eye(3), np.zeros(3), mesh)

    def floor_tree(self) -> coal.BVHModelOBBRSS:
        """Every near-horizontal face (either side up: real floors are often double-sided)."""
        if self.floor is None:
            cos = math.cos(math.radians(self.max_slope_deg))
            parts = [m.submesh([np.abs(m.face_normals[:, 2]) >= cos], append=True)
                     for m in self.meshes]  # fmt: skip
            merged = trimesh.util.concatenate([p for p in parts if len(p.faces)])
            self.floor = bvh(merged.vertices, merged.faces)
        return self.floor

    def near(self, center: np.ndarray, radius: float) -> Iterable[Solid]:
        """The solids whose AABB comes within `radius` of `center`."""
        for s in self.solids:
            gap = np.maximum(np.maximum(s.lo - center, center - s.hi), 0.0)
            if float(gap @ gap) <= radius * radius:
                yield s


_UP = {
    "z": np.eye(3),
    "y": Rotation.from_euler("x", 90, degrees=True).as_matrix(),
    "-y": Rotation.from_euler("x", -90, degrees=True).as_matrix(),
    "x": Rotation.from_euler("y", -90, degrees=True).as_matrix(),
    "-x": Rotation.from_euler("y", 90, degrees=True).as_matrix(),
    "-z": Rotation.from_euler("x", 180, degrees=True).as_matrix(),
}
_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}


def _mesh_entry(scene: ValidatorScene, entry: dict, base: Path, name: str) -> None:
    for key in ("include", "exclude"):
        if key in entry:
            raise ValueError(f"{name}: '{key}' is not supported by the independent validator")
    path = Path(entry["file"])
    mesh = trimesh.load(path if path.is_absolute() else base / path, force="mesh")
    v = np.asarray(mesh.vertices, float) @ _UP[entry.get("up_axis", "z")].T
    scale = entry.get("scale", 1.0)
    v = v * (_UNITS[scale] if isinstance(scale, str) else np.asarray(scale, float))
    R = Rotation.from_euler("xyz", entry.get("rpy_deg", [0, 0, 0]), degrees=True).as_matrix()
    v = v @ R.T + np.asarray(entry.get("position", [0, 0, 0]), float)
    scene.add_triangles(name, v, np.asarray(mesh.faces))


def _ground(scene: ValidatorScene, ground: dict, gaps: list[dict]) -> None:
    """The slab (top at z = 0) as boxes over the cells of the rectangle that no gap covers."""
    lo, hi = np.asarray(ground["min"], float), np.asarray(ground["max"], float)
    depths = [float(g["depth"]) for g in gaps if "depth" in g]
    thick = float(ground.get("thickness", 0.1))
    total = thick + max(depths, default=0.0)
    cuts = [(np.asarray(g["min"], float), np.asarray(g["max"], float)) for g in gaps]
    xs = sorted({lo[0], hi[0], *(min(max(c[k][0], lo[0]), hi[0]) for c in cuts for k in (0, 1))})
    ys = sorted({lo[1], hi[1], *(min(max(c[k][1], lo[1]), hi[1]) for c in cuts for k in (0, 1))})
    for x0, x1 in zip(xs, xs[1:], strict=False):
        for y0, y1 in zip(ys, ys[1:], strict=False):
            mid = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
            if x1 - x0 < 1e-9 or y1 - y0 < 1e-9:
                continue
            if any(np.all(mid > a) and np.all(mid < b) for a, b in cuts):
                continue
            scene.add_box("ground", [*mid, -total / 2], [x1 - x0, y1 - y0, total], 0.0)
    for i, g in enumerate(gaps):
        if "depth" in g:
            a, b = np.asarray(g["min"], float), np.asarray(g["max"], float)
            c = [*((a + b) / 2), -float(g["depth"]) - thick / 2]
            scene.add_box(g.get("name", f"gap[{i}]"), c, [*(b - a), thick], 0.0)


def _stairs(scene: ValidatorScene, e: dict, name: str) -> None:
    """One box per step, each from the origin's z up to its tread."""
    yaw = math.radians(float(e.get("yaw_deg", 0.0)))
    R = Rotation.from_euler("z", yaw).as_matrix()
    steps, rise, tread = int(e["steps"]), float(e["rise"]), float(e["tread"])
    origin = np.asarray(e["origin"], float)
    for i in range(steps):
        u0 = i * tread
        u1 = (i + 1) * tread + (float(e.get("landing", 0.0)) if i == steps - 1 else 0.0)
        h = (i + 1) * rise
        center = origin + R @ np.array([(u0 + u1) / 2, 0.0, h / 2])
        scene.add_box(f"{name}/step{i}", center, [u1 - u0, float(e["width"]), h], yaw)


def _ramp(scene: ValidatorScene, e: dict, name: str) -> None:
    L, W, H = float(e["length"]), float(e["width"]), float(e["height"])
    t = e.get("thickness")
    prof = [(0, 0), (L, H), (L, 0)]
    if t is not None and float(t) < H:
        prof = [(0, 0), (L, H), (L, H - float(t)), (L * float(t) / H, 0)]
    local = np.array([(u, s * W / 2, z) for u, z in prof for s in (-1, 1)], float)
    R = Rotation.from_euler("z", float(e.get("yaw_deg", 0.0)), degrees=True).as_matrix()
    pts = local @ R.T + np.asarray(e["start"], float)
    hull = trimesh.Trimesh(vertices=pts).convex_hull
    scene.add(name, convex(pts), np.eye(3), np.zeros(3), hull)


def scene_from_toml(path: str | os.PathLike, boxes: Sequence[dict] = ()) -> ValidatorScene:
    """The scene file's geometry plus virtual boxes ({"center", "size", "yaw" (rad)})."""
    path = Path(path)
    data = tomllib.loads(path.read_text())
    scene = ValidatorScene()
    unsupported = [k for k in ("rubble", "scan") if data.get(k)]
    if unsupported:
        raise ValueError(f"{path}: the independent validator cannot rebuild {unsupported[0]}")
    if "ground" in data.get("scene", {}):
        _ground(scene, data["scene"]["ground"], data.get("gap", []))
    for i, e in enumerate(data.get("mesh", [])):
        _mesh_entry(scene, e, path.parent, e.get("name", f"mesh[{i}]"))
    for i, e in enumerate(data.get("box", [])):
        size = e["size"] if isinstance(e["size"], list) else [e["size"]] * 3
        yaw = math.radians(float(e.get("yaw_deg", 0.0)))
        scene.add_box(e.get("name", f"box[{i}]"), e["center"], size, yaw)
    for i, e in enumerate(data.get("stairs", [])):
        _stairs(scene, e, e.get("name", f"stairs[{i}]"))
    for i, e in enumerate(data.get("ramp", [])):
        _ramp(scene, e, e.get("name", f"ramp[{i}]"))
    add_boxes(scene, boxes)
    if not scene.solids:
        raise ValueError(f"{path}: no geometry the validator can build")
    return scene


def add_boxes(scene: ValidatorScene, boxes: Sequence[dict]) -> None:
    for k, b in enumerate(boxes):
        scene.add_box(f"obstacle[{b.get('id', k)}]", b["center"], b["size"], b.get("yaw", 0.0))


def scene_from_triangles(
    vertices: np.ndarray, faces: np.ndarray, boxes: Sequence[dict] = ()
) -> ValidatorScene:
    """A scene given as one triangle soup (a caller's own mesh) plus virtual boxes."""
    scene = ValidatorScene()
    scene.add_triangles("mesh", vertices, faces)
    add_boxes(scene, boxes)
    return scene
