"""A generated two-storey office building, for scale tests and benchmarks.

`building_scene(side)` makes a side × side m building, 6 m tall: a ground slab, a first-floor
slab at 3 m with an opening over a straight 30-step staircase (0.10 m rise) along the north
wall, outer walls, a grid of ~5 m rooms on both floors with a doorway in every wall, a corridor
along the stairs, and furniture-like clutter (tables, chairs, shelves, round stools, lamps,
plants) along the room walls, dense enough that the triangle count grows with the floor area
(~1M triangles at 50 m). The start is in the south-west room of the ground floor, the goal in
the far (south-east) room upstairs, so a plan crosses both floors and climbs the stairs.

Geometry is built as instanced templates in numpy (a box, a cylinder, a sphere, each placed by
a 4x4 transform), so a million triangles take about a second to make. `write_building` writes
the scene as a TOML file plus binary PLY meshes, so a benchmark can time a real import.

    python -m hyperguider.scene.building --side 50 --out /tmp/building50
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from hyperguider.pose import Pose
from hyperguider.scene._model import Scene, SceneMesh
from hyperguider.scene._primitives import stairs_mesh

STOREY = 3.0
"""Floor-to-floor height (m)."""
SLAB = 0.2
"""Floor slab thickness (m); a storey's walls stand from its floor to the next slab."""
WALL = 0.15
"""Interior wall thickness (m); outer walls are 0.2 m."""
DOOR_W, DOOR_H = 1.0, 2.1
RISE, TREAD, STAIR_W = 0.10, 0.25, 1.2
CORRIDOR = 3.2
"""Depth of the north strip (stairs plus a walking lane beside them) on both floors."""
ROOM = 5.0
"""Target room size (m)."""
TRIS_PER_M2 = 200.0
"""Clutter triangles per square metre of floor (both floors): ~1M triangles at 50 m."""


def _templates() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Unit shapes (vertices, faces): a unit cube and unit-radius/height cylinders, a sphere."""
    shapes = {
        "box": trimesh.creation.box(extents=(1.0, 1.0, 1.0)),
        "cyl32": trimesh.creation.cylinder(radius=1.0, height=1.0, sections=32),
        "cyl96": trimesh.creation.cylinder(radius=1.0, height=1.0, sections=96),
        "sphere": trimesh.creation.icosphere(subdivisions=3, radius=1.0),
    }
    return {k: (np.asarray(m.vertices), np.asarray(m.faces)) for k, m in shapes.items()}


_TEMPLATES = _templates()


@dataclass
class _Batch:
    """Instances of templates, kept as arrays until the end: (template, centre, size, yaw)."""

    parts: dict[str, list[np.ndarray]] = field(default_factory=dict)

    def add(self, kind: str, center, size, yaw: float = 0.0) -> None:
        self.parts.setdefault(kind, []).append(np.array([*center, *size, yaw], dtype=float))

    def mesh(self) -> trimesh.Trimesh:
        verts, faces, n = [], [], 0
        for kind, rows in self.parts.items():
            tv, tf = _TEMPLATES[kind]
            p = np.array(rows)
            c, s, yaw = p[:, :3], p[:, 3:6], p[:, 6]
            if kind != "box":  # unit-radius templates: size is the diameter
                s = s * np.array([0.5, 0.5, 1.0])
            local = tv[None] * s[:, None]
            cs, sn = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
            x = local[..., 0] * cs - local[..., 1] * sn
            y = local[..., 0] * sn + local[..., 1] * cs
            v = np.stack([x, y, local[..., 2]], axis=-1) + c[:, None]
            k = len(p)
            f = tf[None] + (np.arange(k) * len(tv))[:, None, None] + n
            verts.append(v.reshape(-1, 3))
            faces.append(f.reshape(-1, 3))
            n += k * len(tv)
        return trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False)

    def triangles(self) -> int:
        return sum(len(r) * len(_TEMPLATES[k][1]) for k, r in self.parts.items())


def _wall(batch: _Batch, a: float, b: float, c: float, axis: int, z0: float, z1: float,
          door: float | None, t: float = WALL) -> None:  # fmt: skip
    """A wall from a to b along `axis` (0: x, 1: y) at the other coordinate c, z0..z1, with a
    doorway centred at `door` (a lintel above it)."""

    def piece(lo: float, hi: float, zlo: float, zhi: float) -> None:
        if hi - lo < 1e-6 or zhi - zlo < 1e-6:
            return
        mid, zc = (lo + hi) / 2, (zlo + zhi) / 2
        centre = (mid, c, zc) if axis == 0 else (c, mid, zc)
        size = (hi - lo, t, zhi - zlo) if axis == 0 else (t, hi - lo, zhi - zlo)
        batch.add("box", centre, size)

    if door is None:
        piece(a, b, z0, z1)
        return
    d0, d1 = door - DOOR_W / 2, door + DOOR_W / 2
    piece(a, d0, z0, z1)
    piece(d1, b, z0, z1)
    piece(d0, d1, z0 + DOOR_H, z1)


def _furniture(batch: _Batch, rng: np.random.Generator, x: float, y: float, z: float,
               yaw: float) -> None:  # fmt: skip
    """One random piece at (x, y) on the floor at height z, about 0.8 m across at most."""
    kind = rng.integers(6)
    c, s = math.cos(yaw), math.sin(yaw)

    def at(dx: float, dy: float, dz: float) -> tuple[float, float, float]:
        return (x + c * dx - s * dy, y + s * dx + c * dy, z + dz)

    if kind == 0:  # table: top and four legs
        batch.add("box", at(0, 0, 0.73), (0.8, 0.6, 0.04), yaw)
        for lx, ly in ((-0.35, -0.25), (-0.35, 0.25), (0.35, -0.25), (0.35, 0.25)):
            batch.add("box", at(lx, ly, 0.355), (0.04, 0.04, 0.71), yaw)
    elif kind == 1:  # chair: seat, back, legs
        batch.add("box", at(0, 0, 0.45), (0.42, 0.42, 0.04), yaw)
        batch.add("box", at(-0.19, 0, 0.7), (0.04, 0.42, 0.46), yaw)
        for lx, ly in ((-0.18, -0.18), (-0.18, 0.18), (0.18, -0.18), (0.18, 0.18)):
            batch.add("box", at(lx, ly, 0.215), (0.03, 0.03, 0.43), yaw)
    elif kind == 2:  # shelf: a tall box with boards
        batch.add("box", at(0, 0, 0.9), (0.35, 0.8, 1.8), yaw)
        for h in (0.4, 0.8, 1.2, 1.6):
            batch.add("box", at(0.2, 0, h), (0.05, 0.8, 0.02), yaw)
    elif kind == 3:  # round stool
        batch.add("cyl96", at(0, 0, 0.44), (0.4, 0.4, 0.04))
        batch.add("cyl32", at(0, 0, 0.21), (0.06, 0.06, 0.42))
    elif kind == 4:  # floor lamp: base, pole, shade
        batch.add("cyl32", at(0, 0, 0.02), (0.3, 0.3, 0.04))
        batch.add("cyl32", at(0, 0, 0.8), (0.03, 0.03, 1.56))
        batch.add("sphere", at(0, 0, 1.6), (0.35, 0.35, 0.35))
    else:  # potted plant
        batch.add("cyl96", at(0, 0, 0.2), (0.4, 0.4, 0.4))
        batch.add("sphere", at(0, 0, 0.7), (0.6, 0.6, 0.6))


def _clutter_room(batch: _Batch, rng: np.random.Generator, x0: float, y0: float, x1: float,
                  y1: float, z: float, budget: int) -> None:  # fmt: skip
    """Pieces along the walls of a room (never in front of the doorways, which sit at the
    middle of each wall, nor in the middle), until the room's triangle budget is spent."""
    keep_clear = DOOR_W / 2 + 0.9
    start = batch.triangles()
    for _ in range(400):
        if batch.triangles() - start >= budget:
            return
        side = rng.integers(4)
        if side < 2:
            px = x0 + 0.5 + rng.uniform(0, 1) * (x1 - x0 - 1.0)
            py = y0 + 0.55 if side == 0 else y1 - 0.55
            off = abs(px - (x0 + x1) / 2)
        else:
            py = y0 + 0.5 + rng.uniform(0, 1) * (y1 - y0 - 1.0)
            px = x0 + 0.55 if side == 2 else x1 - 0.55
            off = abs(py - (y0 + y1) / 2)
        if off < keep_clear:
            continue
        _furniture(batch, rng, px, py, z, rng.uniform(0, math.pi))


@dataclass(frozen=True)
class BuildingLayout:
    """Where things are in a generated building (what tests and benchmarks need to know)."""

    side: float
    rooms: tuple[int, int]
    """Rooms per floor along x and y (south of the corridor)."""
    stairs_x: tuple[float, float]
    """x span of the staircase (it climbs towards +x) along the north wall."""
    stairs_y: float
    """y of the staircase's centre line."""
    start: Pose
    goal: Pose


def building_layout(side: float) -> BuildingLayout:
    """The room grid, stairs and poses of `building_scene(side)`, without building it."""
    side = float(side)
    run = round(STOREY / RISE) * TREAD
    if side < run + 2.0:
        raise ValueError(f"a building needs side >= {run + 2.0:.1f} m for its stairs, got {side}")
    nx = max(1, round((side - 0.4) / ROOM))
    ny = max(1, round((side - 0.2 - CORRIDOR) / ROOM))
    rx, ry = (side - 0.4) / nx, (side - 0.2 - CORRIDOR) / ny
    stand = 0.28
    start = Pose((0.2 + rx / 2, 0.2 + ry / 2, stand), 0.0)
    goal = Pose((side - 0.2 - rx / 2, 0.2 + ry / 2, STOREY + stand), 0.0)
    x0 = 1.0
    return BuildingLayout(
        side, (nx, ny), (x0, x0 + run), side - 0.2 - 0.05 - STAIR_W / 2, start, goal
    )


def building_scene(side: float = 50.0, *, seed: int = 0, clutter: float = TRIS_PER_M2) -> Scene:
    """A two-storey building of side × side × 6 m (see the module docstring)."""
    lay = building_layout(side)
    side = lay.side
    rng = np.random.default_rng(seed)
    nx, ny = lay.rooms
    rx, ry = (side - 0.4) / nx, (side - 0.2 - CORRIDOR) / ny
    sx0, sx1 = lay.stairs_x
    sy0 = lay.stairs_y - STAIR_W / 2 - 0.05  # south edge of the stair opening

    slabs, walls = _Batch(), _Batch()
    slabs.add("box", (side / 2, side / 2, -SLAB / 2), (side, side, SLAB))
    # First-floor slab with the stair opening cut out: four rectangles around it.
    z1 = STOREY - SLAB / 2
    for xa, xb, ya, yb in (
        (0.0, side, 0.0, sy0),
        (0.0, sx0, sy0, side),
        (sx1, side, sy0, side),
    ):
        slabs.add("box", ((xa + xb) / 2, (ya + yb) / 2, z1), (xb - xa, yb - ya, SLAB))
    clutter_f = [_Batch(), _Batch()]
    for floor in range(2):
        zf = floor * STOREY
        zt = zf + STOREY - SLAB
        # Outer walls.
        for c, axis in ((0.1, 0), (side - 0.1, 0), (0.1, 1), (side - 0.1, 1)):
            _wall(walls, 0.0, side, c, axis, zf, zt, None, t=0.2)
        # Walls between rooms (along y at x = const, along x at y = const), each with a door.
        for i in range(1, nx):
            x = 0.2 + i * rx
            for j in range(ny):
                a, b = 0.2 + j * ry, 0.2 + (j + 1) * ry
                _wall(walls, a, b, x, 1, zf, zt, (a + b) / 2)
        for j in range(1, ny + 1):
            y = 0.2 + j * ry
            for i in range(nx):
                a, b = 0.2 + i * rx, 0.2 + (i + 1) * rx
                _wall(walls, a, b, y, 0, zf, zt, (a + b) / 2)
        budget = int(clutter * rx * ry)
        for i in range(nx):
            for j in range(ny):
                x0, y0 = 0.2 + i * rx + WALL / 2, 0.2 + j * ry + WALL / 2
                x1, y1 = x0 + rx - WALL, y0 + ry - WALL
                _clutter_room(clutter_f[floor], rng, x0, y0, x1, y1, zf, budget)
    # A railing along the opening's south edge upstairs, open at the top of the stairs.
    walls.add(
        "box", ((sx0 + sx1 - 1.5) / 2, sy0 - 0.05, STOREY + 0.5), (sx1 - 1.5 - sx0, 0.05, 1.0)
    )
    stairs = stairs_mesh((sx0, lay.stairs_y, 0.0), 0.0, round(STOREY / RISE), RISE, TREAD, STAIR_W)
    meshes = [
        SceneMesh("slabs", slabs.mesh(), "concrete", False),
        SceneMesh("walls", walls.mesh(), "concrete", False),
        SceneMesh("stairs", stairs, "wood", True),
        SceneMesh("furniture-ground", clutter_f[0].mesh(), "concrete", False),
        SceneMesh("furniture-upper", clutter_f[1].mesh(), "concrete", False),
    ]
    return Scene(
        name=f"building{side:g}",
        description=f"Generated two-storey building, {side:g} x {side:g} x 6 m, stairs inside",
        path=None,
        voxel_size=0.05,
        robot="go1",
        start=lay.start,
        goal=lay.goal,
        meshes=meshes,
    )


def write_building(out: Path, side: float = 50.0, *, seed: int = 0) -> Path:
    """Write the building as `<out>/building.toml` plus one binary PLY per part; returns the
    TOML's path (load it with `load_scene`)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scene = building_scene(side, seed=seed)
    lines = [
        "[scene]",
        f'name = "{scene.name}"',
        f'description = "{scene.description}"',
        f"voxel_size = {scene.voxel_size}",
        f'robot = "{scene.robot}"',
        "",
    ]
    for key, pose in (("start", scene.start), ("goal", scene.goal)):
        lines += [f"[scene.{key}]", f"position = {list(pose.position)}", "yaw_deg = 0.0", ""]
    for m in scene.meshes:
        file = out / f"{m.name}.ply"
        m.mesh.export(file)
        fill = "true" if m.fill else "false"
        lines += ["[[mesh]]", f'name = "{m.name}"', f'file = "{file.name}"',
                  f'terrain = "{m.terrain}"', f"fill = {fill}", ""]  # fmt: skip
    path = out / "building.toml"
    path.write_text("\n".join(lines))
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--side", type=float, default=50.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    path = write_building(args.out, args.side, seed=args.seed)
    print(path)


if __name__ == "__main__":
    main()
