"""Scene files → Scene: find built-ins, parse TOML, validate, build and import geometry."""

from __future__ import annotations

import importlib.resources
import math
import os
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from hyperguider.errors import SceneError
from hyperguider.pose import Pose
from hyperguider.scene import _primitives as prim
from hyperguider.scene._checks import (
    pose_warnings,
    up_axis_guess,
    up_evidence,
    upside_down_warning,
)
from hyperguider.scene._meshfile import import_mesh
from hyperguider.scene._model import DEFAULT_TERRAINS, OperatorBox, Scene, SceneMesh, Terrain
from hyperguider.scene._scan import import_scan
from hyperguider.scene._schema import Context, validate

_NEW_TERRAIN_COLOR = (128, 128, 128)


def builtin_dir() -> Path:
    """Folder of the built-in scene files: the installed `hyperguider.builtin_scenes` package,
    or the checkout's top-level `scenes/` when running from source without installing."""
    try:
        root = importlib.resources.files("hyperguider.builtin_scenes")
        path = Path(str(root))
        if path.is_dir():
            return path
    except ModuleNotFoundError:
        pass
    return Path(__file__).resolve().parents[2] / "scenes"


def list_scenes() -> list[tuple[str, str]]:
    """(name, one-line description) of every built-in scene, sorted by name."""
    out = []
    for path in sorted(builtin_dir().glob("*.toml")):
        data = _read_toml(path)
        scene = data.get("scene", {})
        desc = scene.get("description", "") if isinstance(scene, dict) else ""
        out.append((path.stem, str(desc)))
    return out


def load_scene(name_or_path: str | os.PathLike) -> Scene:
    """Load a built-in scene by name ("stairs10") or a scene file by path (anything ending in
    .toml or holding a path separator, or any os.PathLike)."""
    text = os.fspath(name_or_path)
    is_path = (
        not isinstance(name_or_path, str)
        or text.endswith(".toml")
        or os.sep in text
        or (os.altsep is not None and os.altsep in text)
    )
    if is_path:
        path = Path(text).expanduser()
        if not path.is_file():
            raise SceneError(f"{text}: no such scene file")
    else:
        path = builtin_dir() / f"{text}.toml"
        if not path.is_file():
            known = ", ".join(name for name, _ in list_scenes()) or "none"
            raise SceneError(f"{text}: no built-in scene of that name (built-ins: {known})")
    data = _read_toml(path)
    scene = scene_from_dict(data, source=str(path), base_dir=path.parent)
    scene.path = path
    return scene


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from exc
    except OSError as exc:
        raise SceneError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise SceneError(f"{path}: not valid TOML: not UTF-8 text ({exc.reason})") from exc


def scene_from_dict(data: dict, *, source: str, base_dir: Path | None) -> Scene:
    """Build a Scene from parsed scene-file data (what tomllib returns).

    `source` labels error messages (a file path or e.g. "<session>"); `base_dir` resolves
    relative mesh files (None: mesh entries need absolute paths)."""
    ctx = Context(source)
    v = validate(ctx, data)
    terrains = _terrains(ctx, v["terrains"])
    meta = v["scene"]

    def terrain(path: str, name: str) -> str:
        if name not in terrains:
            known = ", ".join(terrains)
            raise ctx.error(path, f"unknown terrain {name!r} (known: {known})")
        return name

    meshes: list[SceneMesh] = []
    names: dict[str, str] = {}  # mesh name -> key path of its entry

    def add(path, entry: dict, default_name: str, mesh, t: str, fill: bool, info=None) -> None:
        name = entry.get("name") or default_name
        if name in names:
            # Default names are unique among themselves, so at least one side was given.
            other = names[name]
            if entry.get("name"):
                raise ctx.error(f"{path}.name", f"duplicate mesh name {name!r} (also {other})")
            raise ctx.error(f"{other}.name", f"mesh name {name!r} is the default name of {path}")
        names[name] = path
        if not (np.isfinite(mesh.vertices).all() and mesh.area > 0):
            raise ctx.error(path, "gives degenerate geometry (sizes too small or too large)")
        meshes.append(SceneMesh(name, mesh, terrain(f"{path}.terrain", t), fill, info or {}))

    def build(path: str, fn: Callable[[], trimesh.Trimesh], key: str) -> trimesh.Trimesh:
        try:
            return fn()
        except ValueError as exc:
            raise ctx.error(f"{path}.{key}", str(exc)) from exc

    ground = meta["ground"]
    if v["gap"] and ground is None:
        raise ctx.error("gap[0]", "a gap cuts the ground: add [scene.ground] first")
    if ground is not None:
        _add_ground(ctx, ground, v["gap"], add, terrain)

    for i, e in enumerate(v["mesh"]):
        p = f"mesh[{i}]"
        mesh, info = import_mesh(ctx, p, e, base_dir)
        add(p, e, p, mesh, e["terrain"], e["fill"], info)
    for i, e in enumerate(v["scan"]):
        p = f"scan[{i}]"
        for suffix, mesh, t, info in import_scan(ctx, p, e, base_dir, meta["voxel_size"], terrain):
            name = (e.get("name") or p) + suffix
            add(p, {**e, "name": name}, name, mesh, t, False, info)
    for i, e in enumerate(v["box"]):
        p = f"box[{i}]"
        m = prim.box_mesh(e["center"], e["size"], math.radians(e["yaw_deg"]))
        add(p, e, p, m, e["terrain"], True)
    for i, e in enumerate(v["stairs"]):
        p = f"stairs[{i}]"
        m = prim.stairs_mesh(
            e["origin"],
            math.radians(e["yaw_deg"]),
            e["steps"],
            e["rise"],
            e["tread"],
            e["width"],
            e["landing"],
        )
        add(p, e, p, m, e["terrain"], True)
    for i, e in enumerate(v["ramp"]):
        p = f"ramp[{i}]"
        m = prim.ramp_mesh(
            e["start"],
            e["length"],
            e["width"],
            e["height"],
            math.radians(e["yaw_deg"]),
            e["thickness"],
        )
        add(p, e, p, m, e["terrain"], True)
    for i, e in enumerate(v["rubble"]):
        p = f"rubble[{i}]"
        if np.any(np.greater(e["min_size"], e["max_size"])):
            raise ctx.error(f"{p}.max_size", f"must not be smaller than min_size {e['min_size']}")
        args = (e["center"], e["extent"], e["count"], e["min_size"], e["max_size"], e["seed"])
        m = build(p, lambda a=args: prim.rubble_mesh(*a), "count")
        add(p, e, p, m, e["terrain"], True)

    if not meshes:
        raise ctx.error(
            "", "the scene has no geometry (add [scene.ground], [[box]], [[mesh]], ...)"
        )
    scene = Scene(
        name=meta["name"] or Path(source).stem,
        description=meta["description"],
        path=None,
        voxel_size=meta["voxel_size"],
        robot=meta["robot"],
        start=_pose(meta["start"]),
        goal=_pose(meta["goal"]),
        meshes=meshes,
        terrains=terrains,
        cut_above=meta["cut_above"],
        operator_boxes=[
            OperatorBox(
                e["name"] or f"operator_box[{i}]",
                e["center"],
                e["size"],
                math.radians(e["yaw_deg"]),
            )
            for i, e in enumerate(v["operator_box"])
        ],
    )
    bounds = scene.bounds()
    for key in ("start", "goal"):
        xyz = np.asarray(getattr(scene, key).position)
        if np.any(xyz[:2] < bounds[0, :2]) or np.any(xyz[:2] > bounds[1, :2]):
            raise ctx.error(
                f"scene.{key}.position",
                f"({xyz[0]:g}, {xyz[1]:g}, {xyz[2]:g}) lies outside the scene's x/y bounds "
                f"x {bounds[0, 0]:.3f}..{bounds[1, 0]:.3f}, "
                f"y {bounds[0, 1]:.3f}..{bounds[1, 1]:.3f}",
            )
        if xyz[2] < bounds[0, 2]:
            raise ctx.error(f"scene.{key}.position", f"z={xyz[2]} is below all geometry")
    scene.warnings = load_checks(scene)
    return scene


def file_scene(file: str | os.PathLike, entry: dict | None = None) -> Scene:
    """A scene of one mesh or point-cloud file alone (a `[[mesh]]` or, for point-cloud
    suffixes, a `[[scan]]` entry with `entry`'s keys), for looking at a file before writing
    its scene: scene-info on a bare file. Start and goal are placeholders over the middle."""
    from hyperguider.scene._scan_formats import SCAN_SUFFIXES, is_bag_folder

    path = Path(file).expanduser().resolve()
    scan = path.suffix.lower() in SCAN_SUFFIXES or is_bag_folder(path)
    section = "scan" if scan else "mesh"
    ctx = Context(str(path))
    data = {"file": str(path), "name": path.stem, **(entry or {})}
    e = validate(ctx, {"scene": {"start": {"position": [0, 0, 0]}, "goal": {"position": [0, 0, 0]}},
                       section: [data]})[section][0]  # fmt: skip
    if section == "mesh":
        mesh, info = import_mesh(ctx, "mesh[0]", e, None)
        meshes = [SceneMesh(path.stem, mesh, e["terrain"], False, info)]
    else:
        parts = import_scan(ctx, "scan[0]", e, None, 0.05, lambda _p, t: t)
        meshes = [SceneMesh(path.stem + suf, m, t, False, info) for suf, m, t, info in parts]
    scene = Scene(path.stem, f"the file {path.name} alone", None, 0.05, "go1",
                  Pose((0.0, 0.0, 0.0)), Pose((0.0, 0.0, 0.0)), meshes)  # fmt: skip
    lo, hi = scene.bounds()
    middle = Pose(((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[2]))
    scene.start = scene.goal = middle
    scene.warnings = load_checks(scene, poses=False)
    return scene


def load_checks(scene: Scene, poses: bool = True) -> list[str]:
    """The warnings `Scene.warnings` holds: upside-down geometry, poses over no geometry."""
    meshes = [m.mesh for m in scene.meshes]
    out = []
    evidence = up_evidence(meshes)
    if evidence.upside_down():
        flips = {"z": "-z", "-z": "z", "y": "-y", "-y": "y", "x": "-x", "-x": "x"}
        hints = {}
        for m in scene.meshes:
            if "up_axis" in m.info and m.name not in hints:
                best, ok, _ = up_axis_guess(m.mesh, m.info)[0]
                hints[m.name] = best if ok and best != m.info["up_axis"] else None
                hints[m.name] = hints[m.name] or flips[m.info["up_axis"]]
        hint = "; ".join(f"{n}: try up_axis = {u!r}" for n, u in hints.items())
        out.append(upside_down_warning(evidence, f" ({hint})" if hint else ""))
    if not poses:
        return out
    return out + pose_warnings(meshes, {"start": scene.start.xyz, "goal": scene.goal.xyz})


def _pose(entry: dict) -> Pose:
    return Pose(entry["position"], math.radians(entry["yaw_deg"]))


def _terrains(ctx: Context, entries: dict[str, dict]) -> dict[str, Terrain]:
    terrains = dict(DEFAULT_TERRAINS)
    for name, e in entries.items():
        base = terrains.get(name)
        if base is None and e["cost"] is None:
            raise ctx.error(f"terrains.{name}.cost", "is required for a new terrain class")
        cost = e["cost"] if e["cost"] is not None else base.cost
        color = e["color"] if e["color"] is not None else (base.color if base else None)
        terrains[name] = Terrain(name, cost, color or _NEW_TERRAIN_COLOR)
    return terrains


def _add_ground(ctx: Context, ground: dict, gaps: list[dict], add, terrain) -> None:
    lo, hi = ground["min"], ground["max"]
    for axis in range(2):
        if not lo[axis] < hi[axis]:
            raise ctx.error("scene.ground.max", f"must exceed scene.ground.min on axis {axis}")
    specs = []
    for i, g in enumerate(gaps):
        for axis in range(2):
            if not g["min"][axis] < g["max"][axis]:
                raise ctx.error(f"gap[{i}].max", f"must exceed gap[{i}].min on axis {axis}")
        if not all(g["min"][a] < hi[a] and g["max"][a] > lo[a] for a in range(2)):
            raise ctx.error(f"gap[{i}]", "does not overlap scene.ground")
        specs.append((g["min"], g["max"], g["depth"]))
    try:
        slab, floors = prim.ground_meshes(lo, hi, ground["thickness"], specs)
    except ValueError as exc:
        raise ctx.error("gap", str(exc)) from exc
    add("scene.ground", {"name": "ground"}, "ground", slab, ground["terrain"], True)
    for i, (g, floor) in enumerate(zip(gaps, floors, strict=True)):
        if floor is not None:
            t = g["terrain"] if g["terrain"] is not None else ground["terrain"]
            add(f"gap[{i}]", g, f"gap[{i}]", floor, t, True)
        elif g["terrain"] is not None:
            terrain(f"gap[{i}].terrain", g["terrain"])
