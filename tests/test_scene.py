"""Scenes: built-ins load with sensible, go1-sized geometry; every malformed input raises
SceneError naming the file and key; primitives and mesh import produce the geometry they say."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import ndimage

from hyperguider.errors import SceneError
from hyperguider.scene import (
    DEFAULT_TERRAINS,
    Scene,
    SceneMesh,
    Terrain,
    list_scenes,
    load_scene,
    scene_from_dict,
)
from hyperguider.scene._load import builtin_dir

TRUNK = 0.28
BUILTINS = [
    "apartment",
    "apartment-scan",
    "cluttered",
    "corridor",
    "detour",
    "doorway",
    "multiterrain",
    "office",
    "office-scan",
    "rough-corridor",
    "stairs10",
    "stairs10-low",
    "stones",
    "trap",
    "two-level",
]


def surface_below(mesh: trimesh.Trimesh, x: float, y: float, z: float) -> float | None:
    """Height of the first surface hit by a ray cast straight down from (x, y, z)."""
    hits, _, _ = mesh.ray.intersects_location([[x, y, z]], [[0.0, 0.0, -1.0]])
    return float(hits[:, 2].max()) if len(hits) else None


def surface_above(mesh: trimesh.Trimesh, x: float, y: float, z: float) -> float | None:
    hits, _, _ = mesh.ray.intersects_location([[x, y, z]], [[0.0, 0.0, 1.0]])
    return float(hits[:, 2].min()) if len(hits) else None


def minimal() -> dict:
    """A small valid scene: ground, one of each primitive."""
    return {
        "scene": {
            "name": "t",
            "ground": {"min": [-2.0, -2.0], "max": [4.0, 2.0]},
            "start": {"position": [-1.0, 0.0, 0.28]},
            "goal": {"position": [3.0, 0.0, 0.78], "yaw_deg": 90.0},
        },
        "box": [{"center": [0.0, 1.5, 0.25], "size": [0.5, 0.5, 0.5]}],
        "stairs": [
            {"origin": [0.0, 0.0, 0.0], "steps": 4, "rise": 0.1, "tread": 0.3, "width": 1.0}
        ],
        "ramp": [{"start": [0.0, -1.5, 0.0], "length": 1.0, "width": 0.5, "height": 0.2}],
        "rubble": [
            {
                "center": [2.0, 1.5, 0.0],
                "extent": [1.0, 0.6],
                "count": 5,
                "min_size": 0.05,
                "max_size": 0.1,
            }
        ],
    }


def build(data: dict) -> Scene:
    return scene_from_dict(data, source="test.toml", base_dir=None)


# --- built-ins ------------------------------------------------------------------------------


def test_list_scenes_names_the_builtins_with_one_line_descriptions():
    scenes = dict(list_scenes())
    assert sorted(scenes) == BUILTINS
    for name, desc in scenes.items():
        assert desc and "\n" not in desc and len(desc) < 120, name
    assert (builtin_dir() / "__init__.py").is_file()  # ships as hyperguider.builtin_scenes


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_loads_with_finite_geometry_and_supported_poses(name):
    scene = load_scene(name)
    assert scene.name == name and scene.path == builtin_dir() / f"{name}.toml"
    assert scene.voxel_size == 0.05 and scene.robot == (
        "solo12" if name == "stairs10-low" else "go1"
    )
    assert scene.meshes
    for m in scene.meshes:
        assert len(m.mesh.faces) > 0 and np.isfinite(m.mesh.vertices).all(), m.name
        assert m.terrain in scene.terrains
        assert m.mesh.is_watertight or not m.fill
    b = scene.bounds()
    assert b.shape == (2, 3) and np.isfinite(b).all() and np.all(b[1] > b[0])
    combined = scene.combined_mesh()
    np.testing.assert_allclose(combined.bounds, b)
    for pose in (scene.start, scene.goal):
        xyz = pose.xyz
        assert np.all(xyz[:2] > b[0, :2]) and np.all(xyz[:2] < b[1, :2])
        floor = surface_below(combined, xyz[0], xyz[1], xyz[2])
        # A scan's floor is where its noisy points say (their mean height per voxel).
        tol = 0.015 if name.endswith("-scan") else 1e-6
        assert floor is not None and floor == pytest.approx(xyz[2] - TRUNK, abs=tol), name
        ceiling = surface_above(combined, xyz[0], xyz[1], floor + 0.01)
        assert ceiling is None or ceiling - floor >= 0.6, name  # room to stand


def test_operator_boxes_are_read_and_checked_with_their_key_path():
    for name in ("trap", "corridor", "detour", "stones", "rough-corridor"):
        scene = load_scene(name)
        assert scene.operator_boxes, name
        for box in scene.operator_boxes:  # the scripted operator never boxes in start or goal
            for pose in (scene.start, scene.goal):
                assert np.any(np.abs(pose.xyz - box.center) > np.asarray(box.size) / 2), name
    data = {
        "scene": {"start": {"position": [0, 0, 0.3]}, "goal": {"position": [1, 0, 0.3]}},
        "box": [{"center": [0, 0, -0.1], "size": [3, 3, 0.2]}],
        "operator_box": [{"center": [0.5, 0, 0.3], "size": [0.2, 0.3, 0.4], "yaw_deg": 90}],
    }
    (box,) = build(data).operator_boxes
    assert box.name == "operator_box[0]" and box.yaw == pytest.approx(np.pi / 2)
    assert box.size == (0.2, 0.3, 0.4)
    data["operator_box"][0]["size"] = [0.2, 0.0, 0.4]
    with pytest.raises(SceneError, match=r"operator_box\[0\]\.size\[1\]"):
        build(data)


def test_stairs10_is_the_papers_case():
    scene = load_scene("stairs10")
    stairs = next(m for m in scene.meshes if m.name == "stairs").mesh
    assert stairs.bounds[1, 2] == pytest.approx(10 * 0.10)
    assert scene.goal.position[2] - scene.start.position[2] == pytest.approx(1.0)
    assert stairs.bounds[0, 0] - scene.start.position[0] == pytest.approx(1.0)
    # Top landing: at least 1.2 m of flat top past the last tread, goal on it.
    combined = scene.combined_mesh()
    for x in np.arange(3.03, 4.2, 0.1):
        assert surface_below(combined, x, 0.0, 2.0) == pytest.approx(1.0)
    size = np.ptp(scene.bounds(), axis=0)
    assert np.all(size <= [6.0 + 1e-9, 3.0 + 1e-9, 1.5])


def test_cluttered_has_a_free_route_between_start_and_goal():
    scene = load_scene("cluttered")
    res = 0.05
    b = scene.bounds()
    nx, ny = np.ceil(np.ptp(b[:, :2], axis=0) / res).astype(int)
    blocked = np.zeros((nx, ny), bool)
    for m in scene.meshes:
        if m.name == "ground":
            continue
        # Rasterize each obstacle's footprint (points sampled over its surface).
        pts = m.mesh.sample(20000, seed=0)
        idx = np.floor((pts[:, :2] - b[0, :2]) / res).astype(int)
        blocked[idx[:, 0].clip(0, nx - 1), idx[:, 1].clip(0, ny - 1)] = True
    blocked = ndimage.binary_fill_holes(blocked)
    # Inflate by the robot's half footprint diagonal (0.38 x 0.28 m) so the trunk fits anywhere.
    radius = int(math.ceil(math.hypot(0.19, 0.14) / res))
    disk = np.hypot(*np.mgrid[-radius : radius + 1, -radius : radius + 1]) <= radius
    free = ~ndimage.binary_dilation(blocked, disk)
    labels, _ = ndimage.label(free)
    s = np.floor((scene.start.xyz[:2] - b[0, :2]) / res).astype(int)
    g = np.floor((scene.goal.xyz[:2] - b[0, :2]) / res).astype(int)
    assert labels[tuple(s)] != 0 and labels[tuple(s)] == labels[tuple(g)]
    # ...and the clutter is in the way: the straight line start→goal is blocked.
    line = np.linspace(s, g, 200).astype(int)
    assert not free[line[:, 0], line[:, 1]].all()


def test_multiterrain_has_patches_ramp_and_step_down():
    scene = load_scene("multiterrain")
    used = {m.terrain for m in scene.meshes}
    assert {"grass", "gravel", "mud", "ice", "concrete", "wood"} <= used
    combined = scene.combined_mesh()
    assert surface_below(combined, 6.3, 0.0, 1.0) == pytest.approx(0.0)
    assert surface_below(combined, 6.7, 0.0, 1.0) == pytest.approx(-0.10)  # the step-down
    assert surface_below(combined, 4.4, 0.0, 1.0) == pytest.approx(0.075)  # half-way up the ramp
    assert surface_below(combined, 1.0, -1.0, 1.0) == pytest.approx(0.05)  # a 5 cm grass slab


def test_two_level_has_a_walkable_space_under_the_canopy_and_two_ways_up():
    scene = load_scene("two-level")
    combined = scene.combined_mesh()
    x, y, _ = scene.start.position
    assert surface_above(combined, x, y, 0.01) >= 0.6 + 0.05
    assert surface_below(combined, x, y, 2.0) == pytest.approx(0.8)  # the canopy's top
    names = {m.name for m in scene.meshes}
    assert {"ramp", "stairs", "platform", "canopy"} <= names
    assert surface_below(combined, 3.99, -1.6, 2.0) == pytest.approx(0.5, abs=0.01)  # ramp top
    assert surface_below(combined, 3.9, 1.6, 2.0) == pytest.approx(0.5)  # last step
    assert scene.goal.position[2] == pytest.approx(0.5 + TRUNK)


# --- errors ---------------------------------------------------------------------------------


def _set(data: dict, path: tuple, value) -> dict:
    d = copy.deepcopy(data)
    node = d
    for key in path[:-1]:
        node = node[key]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


_DELETE = object()

ERROR_CASES = [
    # (path into minimal(), new value, text the message must hold)
    (("boxes",), [], "boxes: unknown key"),
    (("stairs", 0, "rsie"), 0.1, "stairs[0].rsie: unknown key (did you mean 'rise'?)"),
    (("scene", "ground", "terain"), "mud", "scene.ground.terain: unknown key"),
    (("stairs", 0, "steps"), "ten", "stairs[0].steps: must be an integer"),
    (("stairs", 0, "steps"), 10.5, "stairs[0].steps: must be an integer"),
    (("stairs", 0, "steps"), 0, "stairs[0].steps: must be positive"),
    (("stairs", 0, "rise"), -0.05, "stairs[0].rise: must be a length of at least"),
    (("stairs", 0, "rise"), True, "stairs[0].rise: must be a number"),
    (("box", 0, "center"), [float("nan"), 0.0, 0.0], "box[0].center[0]: must be a finite"),
    (("box", 0, "center"), [0.0, 0.0], "box[0].center: must be an array of 3"),
    (("box", 0, "size"), [0.5, 0.0, 0.5], "box[0].size[1]: must be a length"),
    (("box", 0, "yaw_deg"), float("inf"), "box[0].yaw_deg: must be a finite"),
    (("box", 0, "terrain"), "lava", "box[0].terrain: unknown terrain 'lava'"),
    (("box",), {"center": [0, 0, 0]}, "box: must be an array of tables (write [[box]])"),
    (("scene", "voxel_size"), 0.0, "scene.voxel_size: must be a length"),
    (("scene", "voxel_size"), "5cm", "scene.voxel_size: must be a number"),
    (("scene", "start"), _DELETE, "scene.start: is required but missing"),
    (("scene", "goal", "position"), [99.0, 0.0, 0.3], "scene.goal.position: "),
    (("scene", "ground", "max"), [-3.0, 2.0], "scene.ground.max: must exceed"),
    (("ramp", 0, "thickness"), -1.0, "ramp[0].thickness: must be a length"),
    (("rubble", 0, "max_size"), 0.01, "rubble[0].max_size: must not be smaller"),
    (("rubble", 0, "count"), 5000, "rubble[0].count: only"),
    (("rubble", 0, "count"), 10**6, "rubble[0].count: must be at most 10000"),
    (("box", 0, "center"), [1e300, 0.0, 0.0], "box[0].center[0]: must be at most 1e+06"),
    (("rubble", 0, "seed"), -1, "rubble[0].seed: must not be negative"),
    (("terrains",), {"lava": {"color": [255, 0, 0]}}, "terrains.lava.cost: is required"),
    (("terrains",), {"mud": {"cost": -1}}, "terrains.mud.cost: must not be negative"),
    (("terrains",), {"mud": {"color": [0, 0, 300]}}, "terrains.mud.color[2]: must be at most"),
    (("terrains",), {"mud": {"colour": "#00ff00"}}, "terrains.mud.colour: unknown key"),
    (("gap",), [{"min": [10.0, 10.0], "max": [11.0, 11.0]}], "gap[0]: does not overlap"),
    (("gap",), [{"min": [1.0, 1.0], "max": [0.0, 2.0]}], "gap[0].max: must exceed"),
    (("gap",), [{"min": [0, 0], "max": [1, 1], "terrain": "x"}], "gap[0].terrain: unknown"),
    (("gap",), [{"min": [-5.0, -5.0], "max": [5.0, 5.0]}], "gap: the gaps remove all"),
    (("mesh",), [{"file": "a.obj", "up_axis": "w"}], "mesh[0].up_axis: must be one of"),
    (("mesh",), [{"file": "a.obj", "fill": 1}], "mesh[0].fill: must be true or false"),
    (("mesh",), [{"file": "a.obj"}], "mesh[0].file: relative path"),
    (("box", 0, "name"), "stairs[0]", "box[0].name: mesh name 'stairs[0]' is the default"),
    (("ramp", 0, "name"), "ground", "ramp[0].name: duplicate mesh name 'ground'"),
]


def _case_id(value) -> str:
    """The same on every xdist worker (a bare object's repr holds its address)."""
    return "<deleted>" if value is _DELETE else str(value)[:30]


@pytest.mark.parametrize(("path", "value", "expect"), ERROR_CASES, ids=_case_id)
def test_bad_input_raises_scene_error_naming_file_and_key(path, value, expect):
    with pytest.raises(SceneError) as info:
        build(_set(minimal(), path, value))
    assert str(info.value).startswith("test.toml: ")
    assert expect in str(info.value)


def test_gap_needs_ground_and_empty_scene_is_an_error():
    data = _set(minimal(), ("scene", "ground"), _DELETE)
    data["gap"] = [{"min": [0, 0], "max": [1, 1]}]
    with pytest.raises(SceneError, match=r"gap\[0\]: a gap cuts the ground"):
        build(data)
    bare = {"scene": {"start": {"position": [0, 0, 0]}, "goal": {"position": [0, 0, 0]}}}
    with pytest.raises(SceneError, match="test.toml: the scene has no geometry"):
        build(bare)
    with pytest.raises(SceneError, match="must be a table"):
        build({"scene": 3})


def _leaf_paths(node, prefix=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaf_paths(v, (*prefix, k))
    elif isinstance(node, list) and node and isinstance(node[0], dict | list):
        for i, v in enumerate(node):
            yield from _leaf_paths(v, (*prefix, i))
    else:
        yield prefix


_PATHS = list(_leaf_paths(minimal()))
_JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 5),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=4),
    st.lists(st.floats(-3, 3), max_size=4),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(_PATHS), _JUNK)
def test_any_corrupted_value_gives_scene_error_or_a_valid_scene(path, value):
    data = _set(minimal(), path, value)
    try:
        scene = build(data)
    except SceneError as exc:
        assert str(exc).startswith("test.toml: ")
    else:
        assert np.isfinite(scene.bounds()).all()


def test_file_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[scene]\nname = "x"\nvoxel_size = = 0.05\n')
    with pytest.raises(SceneError, match=r"bad\.toml: not valid TOML.*line 3"):
        load_scene(bad)
    with pytest.raises(SceneError, match="no such scene file"):
        load_scene(tmp_path / "missing.toml")
    with pytest.raises(SceneError, match="no built-in scene of that name.*stairs10"):
        load_scene("stairs11")

    scene_file = tmp_path / "s.toml"
    header = (
        "[scene]\nstart = {position = [0, 0, 0.3]}\ngoal = {position = [0, 0, 0.3]}\n"
        "[scene.ground]\nmin = [-1, -1]\nmax = [1, 1]\n"
    )
    scene_file.write_text(header + '[[mesh]]\nfile = "nothere.stl"\n')
    with pytest.raises(SceneError, match=r"s\.toml: mesh\[0\]\.file: no such mesh file"):
        load_scene(scene_file)

    (tmp_path / "empty.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")  # vertices, no faces
    scene_file.write_text(header + '[[mesh]]\nfile = "empty.obj"\n')
    with pytest.raises(SceneError, match=r"s\.toml: mesh\[0\]\.file: .*(no triangles|cannot load)"):
        load_scene(scene_file)

    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")  # zero area
    scene_file.write_text(header + '[[mesh]]\nfile = "flat.obj"\n')
    with pytest.raises(SceneError, match=r"mesh\[0\]\.file: .*(degenerate|no triangles)"):
        load_scene(scene_file)

    trimesh.creation.box().export(tmp_path / "garbage.stl")
    (tmp_path / "garbage.stl").write_bytes(b"\x00\x01not an stl at all" * 3)
    scene_file.write_text(header + '[[mesh]]\nfile = "garbage.stl"\n')
    with pytest.raises(SceneError, match=r"mesh\[0\]\.file: "):
        load_scene(scene_file)

    open_mesh = trimesh.creation.box()
    open_mesh.update_faces(np.arange(len(open_mesh.faces) - 2))  # drop one side
    open_mesh.export(tmp_path / "open.stl")
    scene_file.write_text(header + '[[mesh]]\nfile = "open.stl"\nfill = true\n')
    with pytest.raises(SceneError, match=r"mesh\[0\]\.fill: fill = true needs a closed"):
        load_scene(scene_file)
    scene_file.write_text(header + '[[mesh]]\nfile = "open.stl"\nfill = false\n')
    assert not load_scene(scene_file).meshes[1].fill


# --- mesh import ----------------------------------------------------------------------------


def test_mesh_file_entry_applies_scale_up_axis_and_transform(tmp_path):
    sub = tmp_path / "meshes"
    sub.mkdir()
    trimesh.creation.box(extents=[1.0, 2.0, 3.0]).export(sub / "block.stl")
    trimesh.creation.box(extents=[1.0, 2.0, 3.0]).export(sub / "block.obj")
    (tmp_path / "s.toml").write_text(
        """
[scene]
start = {position = [0, 0, 0.3]}
goal = {position = [1, 0, 0.3]}
[terrains.carpet]
cost = 0.2
color = "#aa2030"
[[mesh]]
name = "y-up"
file = "meshes/block.stl"
scale = 0.5
up_axis = "y"
position = [1.0, 2.0, 3.0]
terrain = "carpet"
fill = true
[[mesh]]
file = "meshes/block.obj"
scale = [2.0, 1.0, 1.0]
rpy_deg = [0.0, 0.0, 90.0]
"""
    )
    scene = load_scene(str(tmp_path / "s.toml"))
    y_up, turned = scene.meshes
    assert (y_up.name, y_up.terrain, y_up.fill) == ("y-up", "carpet", True)
    # Scaled in file axes to 0.5 x 1 x 1.5; file +y becomes world +z, file +z world -y.
    np.testing.assert_allclose(y_up.mesh.extents, [0.5, 1.5, 1.0], atol=1e-9)
    np.testing.assert_allclose(y_up.mesh.centroid, [1.0, 2.0, 3.0], atol=1e-9)
    assert y_up.mesh.volume == pytest.approx(0.75)
    # Scaled to 2 x 2 x 3, then turned 90 degrees about z: x and y swap.
    np.testing.assert_allclose(turned.mesh.extents, [2.0, 2.0, 3.0], atol=1e-9)
    assert (turned.name, turned.terrain, turned.fill) == ("mesh[1]", "concrete", False)
    assert scene.terrain_names()[-1] == "carpet"
    assert scene.terrains["carpet"] == Terrain("carpet", 0.2, (0xAA, 0x20, 0x30))
    assert scene.name == "s" and scene.path == tmp_path / "s.toml"


# --- primitives -----------------------------------------------------------------------------


@pytest.mark.parametrize("yaw", [0.0, 90.0])
def test_stairs_geometry(yaw):
    data = minimal()
    data["stairs"][0].update(origin=[0.5, 0.0, 0.0], yaw_deg=yaw, landing=0.6, width=1.0)
    scene = build(data)
    stairs = next(m.mesh for m in scene.meshes if m.name == "stairs[0]")
    assert stairs.is_watertight and stairs.volume > 0
    run, top = 4 * 0.3 + 0.6, 4 * 0.1
    along = np.array([math.cos(math.radians(yaw)), math.sin(math.radians(yaw)), 0.0])
    across = np.abs(np.cross(along, [0, 0, 1]))
    lo = np.array([0.5, 0.0, 0.0]) - 0.5 * across
    hi = np.array([0.5, 0.0, 0.0]) + run * along + 0.5 * across + [0, 0, top]
    np.testing.assert_allclose(stairs.bounds, [np.minimum(lo, hi), np.maximum(lo, hi)], atol=1e-9)
    for i in range(4):  # step i's top is at (i + 1) * rise, mid-tread
        p = np.array([0.5, 0.0, 0.0]) + (i + 0.5) * 0.3 * along
        assert surface_below(stairs, p[0], p[1], 5.0) == pytest.approx((i + 1) * 0.1)
    assert stairs.volume == pytest.approx(0.3 * 0.1 * (1 + 2 + 3 + 4) + 0.6 * top)


def test_ramp_wedge_and_slab():
    data = minimal()
    ramp = data["ramp"][0]
    ramp.update(start=[1.0, 0.0, 0.0], length=2.0, width=1.0, height=0.5, yaw_deg=180.0)
    wedge = next(m.mesh for m in build(data).meshes if m.name == "ramp[0]")
    np.testing.assert_allclose(wedge.bounds, [[-1.0, -0.5, 0.0], [1.0, 0.5, 0.5]], atol=1e-9)
    assert wedge.volume == pytest.approx(2.0 * 1.0 * 0.5 / 2)
    assert surface_below(wedge, 0.0, 0.0, 5.0) == pytest.approx(0.25)  # half-way along
    ramp["thickness"] = 0.1
    slab = next(m.mesh for m in build(data).meshes if m.name == "ramp[0]")
    assert slab.is_watertight
    assert surface_below(slab, 0.0, 0.0, 5.0) == pytest.approx(0.25)
    assert not slab.contains([[-0.8, 0.0, 0.1]])[0]  # free space under the high end
    assert slab.contains([[-0.8, 0.0, 0.42]])[0]
    assert slab.bounds[0, 2] == pytest.approx(0.0)


def test_box_yaw_and_ground_gaps():
    data = minimal()
    data["box"][0].update(center=[0.0, 1.0, 0.5], size=[1.0, 1.0, 1.0], yaw_deg=45.0)
    data["gap"] = [
        {"min": [1.0, -2.5], "max": [2.0, -1.0]},  # a hole, off the ground's edge too
        {"min": [2.5, -1.0], "max": [3.5, 1.0], "depth": 0.3, "terrain": "mud"},  # a pit
    ]
    scene = build(data)
    by_name = {m.name: m for m in scene.meshes}
    half = math.sqrt(0.5)
    np.testing.assert_allclose(by_name["box[0]"].mesh.bounds[:, 0], [-half, half], atol=1e-9)
    ground = by_name["ground"].mesh
    assert ground.is_watertight
    assert surface_below(ground, 1.5, -1.5, 1.0) is None  # the hole
    assert surface_below(ground, 0.5, -1.5, 1.0) == pytest.approx(0.0)
    assert ground.bounds[0, 2] == pytest.approx(-0.4)  # deep enough to wall the pit in
    pit = by_name["gap[1]"]
    assert pit.terrain == "mud" and "gap[0]" not in by_name
    assert surface_below(scene.combined_mesh(), 3.0, 0.0, 1.0) == pytest.approx(-0.3)


def test_rubble_is_deterministic_for_a_seed_and_sits_on_its_level():
    data = minimal()
    data["rubble"][0].update(center=[2.0, 0.0, 0.1], count=12, extent=[1.5, 1.5], seed=3)
    a = next(m.mesh for m in build(data).meshes if m.name == "rubble[0]")
    b = next(m.mesh for m in build(data).meshes if m.name == "rubble[0]")
    np.testing.assert_array_equal(a.vertices, b.vertices)
    data["rubble"][0]["seed"] = 4
    c = next(m.mesh for m in build(data).meshes if m.name == "rubble[0]")
    assert a.vertices.shape == c.vertices.shape and not np.allclose(a.vertices, c.vertices)
    blocks = a.split(only_watertight=True)
    assert len(blocks) == 12
    for blk in blocks:
        assert blk.bounds[0, 2] == pytest.approx(0.1)
        assert 0.05 - 1e-9 <= blk.bounds[1, 2] - 0.1 <= 0.1 + 1e-9
        assert abs(blk.centroid[0] - 2.0) <= 0.75 and abs(blk.centroid[1]) <= 0.75
    volume = sum(blk.volume for blk in blocks)
    assert a.volume == pytest.approx(volume)  # no two blocks overlap


# --- terrains and the data model ------------------------------------------------------------


def test_terrains_defaults_overrides_and_ids():
    assert list(DEFAULT_TERRAINS) == ["concrete", "gravel", "grass", "mud", "ice", "wood"]
    assert all(t.cost >= 0 for t in DEFAULT_TERRAINS.values())
    data = minimal()
    data["terrains"] = {"mud": {"cost": 3.0}, "sand": {"cost": 0.8, "color": [230, 210, 150]}}
    data["box"][0]["terrain"] = "sand"
    scene = build(data)
    assert scene.terrain_names() == [*DEFAULT_TERRAINS, "sand"]
    assert scene.terrains["mud"] == Terrain("mud", 3.0, DEFAULT_TERRAINS["mud"].color)
    assert DEFAULT_TERRAINS["mud"].cost == 1.5  # the defaults are not changed
    assert scene.meshes[[m.name for m in scene.meshes].index("box[0]")].terrain == "sand"
    with pytest.raises(SceneError, match="cost"):
        Terrain("x", -1.0, (0, 0, 0))
    with pytest.raises(SceneError, match="color"):
        Terrain("x", 1.0, (0, 0, 256))


def test_scene_from_dict_defaults_and_poses():
    scene = build(minimal())
    assert (scene.name, scene.description, scene.path) == ("t", "", None)
    assert (scene.voxel_size, scene.robot) == (0.05, "go1")
    assert scene.goal.yaw == pytest.approx(math.pi / 2)
    assert [m.name for m in scene.meshes] == [
        "ground",
        "box[0]",
        "stairs[0]",
        "ramp[0]",
        "rubble[0]",
    ]
    assert all(isinstance(m, SceneMesh) and m.fill for m in scene.meshes)
    np.testing.assert_allclose(scene.bounds(), [[-2.0, -2.0, -0.1], [4.0, 2.0, 0.5]], atol=1e-9)
    empty = Scene("e", "", None, 0.05, "go1", scene.start, scene.goal, [], {})
    with pytest.raises(SceneError, match="no geometry"):
        empty.bounds()


def test_load_scene_accepts_paths_in_several_forms(tmp_path):
    src = builtin_dir() / "stairs10.toml"
    (tmp_path / "copy.toml").write_text(src.read_text())
    for arg in (tmp_path / "copy.toml", str(tmp_path / "copy.toml"), str(src)):
        scene = load_scene(arg)
        assert scene.name == "stairs10" and len(scene.meshes) == 2
    assert Path(load_scene("stairs10").path) == src


def _doc_rows() -> dict[str, list[str]]:
    text = (Path(__file__).resolve().parents[1] / "docs" / "scenes.md").read_text()
    table = text[text.index("| name | what | bounds (m) | start | goal |") :]
    rows = {}
    for line in table.splitlines()[2:]:
        if not line.startswith("| `"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0].strip("`")] = cells
    return rows


def _numbers(text: str) -> list[float]:
    import re

    return [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", text)]


def test_builtin_table_in_docs_matches_the_files():
    """docs/scenes.md's table of built-ins: one row per file, and its bounds, start, goal and
    stairs rise are the files' (the table once gave stairs10 a 0.05 m rise and goal z 0.78)."""
    import tomllib

    rows = _doc_rows()
    assert sorted(rows) == BUILTINS
    for name, (_, what, bounds, start, goal) in rows.items():
        scene = load_scene(name)
        b = scene.bounds()
        want = [b[0, 0], b[1, 0], b[0, 1], b[1, 1], b[0, 2], b[1, 2]]
        np.testing.assert_allclose(_numbers(bounds), want, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(_numbers(start)[:3], scene.start.xyz, err_msg=name)
        np.testing.assert_allclose(_numbers(goal)[:3], scene.goal.xyz, err_msg=name)
        if "rise " in what:
            data = tomllib.loads((builtin_dir() / f"{name}.toml").read_text())
            rise = _numbers(what.split("rise ", 1)[1])[0]
            assert rise == data["stairs"][0]["rise"], name
