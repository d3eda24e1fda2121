"""Importing real-world files: a -Y-up Collada room in inches with a door leaf to leave out,
and point-cloud scans (PLY with outliers, LAS, CSV), each planned end to end; the placement
order; scene-info and the load warnings; errors and notices in metres."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import trimesh
from _scene_files import (
    INCH,
    box,
    room_parts,
    sampled_scan,
    to_file_frame,
    write_collada,
    write_las,
)

from hyperguider.cli import main
from hyperguider.errors import NoPathError, SceneError
from hyperguider.robot import load_robot
from hyperguider.scene import load_scene, scene_from_dict
from hyperguider.scene._scan import read_points
from hyperguider.scene_info import scene_report
from hyperguider.session import OperatorNotice, Session

# The room's root node: turned 90 degrees about the file's up axis (-y) and moved, in inches.
NODE = trimesh.transformations.rotation_matrix(math.pi / 2, [0, -1, 0])
NODE[:3, 3] = [40.0, -7.0, 12.0]

POSES = """
[scene]
start = {position = [0.4, 0.0, 0.28]}
goal = {position = [3.4, 0.0, 0.28]}
"""


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    """room.dae: the room, -Y up after the node matrices, in inches; the file declares
    Y_UP and inches, which the loader reports but does not apply."""
    folder = tmp_path_factory.mktemp("room")
    write_collada(
        folder / "room.dae",
        room_parts(),
        file_from_world=to_file_frame("-y", INCH),
        node_matrix=NODE,
        declared_up="Y_UP",
        declared_unit_m=INCH,
    )
    return folder


def room_scene(
    folder, extra='exclude = ["Door*"]', up="-y", name="room", poses=POSES, scale='"in"'
):
    toml = folder / f"{name}.toml"
    toml.write_text(
        poses + f'[[mesh]]\nname = "room"\nfile = "room.dae"\nup_axis = "{up}"\n'
        f"scale = {scale}\nfill = true\n{extra}\n"
    )
    return load_scene(toml)


def test_collada_room_in_inches_minus_y_up_comes_out_in_metres_z_up(room):
    scene = room_scene(room, extra="")
    mesh = scene.meshes[0]
    expected = trimesh.util.concatenate(list(room_parts().values()))
    np.testing.assert_allclose(mesh.mesh.bounds, expected.bounds, atol=1e-6)
    assert mesh.mesh.volume == pytest.approx(expected.volume, rel=1e-6)
    assert mesh.info["declared_unit_m"] == pytest.approx(INCH)
    assert mesh.info["declared_up_axis"] == "y"
    assert sorted(p.split("/")[1] for p in mesh.info["parts"]) == sorted(room_parts())
    assert scene.warnings == []


def test_placement_order_is_scene_graph_up_axis_scale_rpy_position(room):
    """A yaw of 90 degrees and a position after the unit scale: the 4 m long room turns to
    lie along y, and moves by exactly the position in metres (not inches)."""
    poses = "[scene]\nstart = {position = [10, 0.4, 0.78]}\ngoal = {position = [10, 3.4, 0.78]}\n"
    extra = "rpy_deg = [0, 0, 90]\nposition = [10.0, 0.0, 0.5]"
    scene = room_scene(room, extra=extra, name="moved", poses=poses)
    parts = trimesh.util.concatenate(list(room_parts().values()))
    turn = trimesh.transformations.rotation_matrix(math.pi / 2, [0, 0, 1])
    turn[:3, 3] = [10.0, 0.0, 0.5]
    np.testing.assert_allclose(
        scene.meshes[0].mesh.bounds, parts.copy().apply_transform(turn).bounds, atol=1e-6
    )


def test_excluded_door_leaf_opens_the_doorway_and_the_room_is_planned_end_to_end(room):
    scene = room_scene(room)
    # A part is known by its nodes' names and ids and its geometry's id.
    assert scene.meshes[0].info["excluded"] == ["Model/Door_Leaf/node3/ID13"]
    with Session(scene, autoplan=False) as session:
        result = session.learn(1)
        stats = result.iterations[-1]
        assert stats.reached_goal
        path = np.array([s.position for s in session.snapshot().result.states])
        # Through the doorway (|y| < 0.4 at the wall), never through the walls.
        at_wall = path[np.abs(path[:, 0] - 2.0) < 0.05]
        assert len(at_wall) and np.all(np.abs(at_wall[:, 1]) < 0.4)


def test_with_the_door_leaf_the_goal_is_unreachable_and_the_error_speaks_metres(room):
    scene = room_scene(room, extra="", name="closed")
    robot = load_robot(scene.robot)
    report = scene_report(scene, robot)
    assert not report.same_region and len(report.region_areas) >= 2
    assert any("separate regions" in w for w in report.warnings)
    with Session(scene, autoplan=False) as session:
        with pytest.raises(NoPathError) as info:
            session.plan_global()
    text = str(info.value)
    # Positions in metres and the floor area on each side of the wall: the floor runs 3 m
    # before the wall and 2 m after it, 2 m wide, less a band along the wall.
    assert "goal at (3.4" in text and "start at (0.4" in text and " m:" in text
    start_area, goal_area = (float(a) for a in re.findall(r"of ([0-9.]+) m²", text))
    assert 5.0 < start_area < 6.0 and 3.0 < goal_area < 4.0, text


def test_upside_down_import_warns_in_scene_info_and_at_load(room, capsys):
    """The room read with up_axis 'y' instead of '-y' hangs below its floor slab."""
    scene = room_scene(room, up="y", name="flipped")
    assert any("upside down" in w and "'-y'" in w for w in scene.warnings), scene.warnings
    assert main(["scene-info", str(room / "flipped.toml"), "--no-maps"]) == 0
    out = capsys.readouterr().out
    assert "looks upside down" in out and "try up_axis = '-y'" in out
    assert "the file declares unit 0.0254 m, up axis y" in out
    # The right way up: no warning, and scene-info says so.
    assert main(["scene-info", str(room / "room.toml"), "--no-maps"]) == 0
    assert "warnings  none" in capsys.readouterr().out


def test_plan_prints_load_warnings(room, capsys):
    room_scene(room, up="y", name="flipped2")
    main(["plan", "--scene", str(room / "flipped2.toml"), "--global-only"])
    err = capsys.readouterr().err
    assert "warning: the geometry looks upside down" in err


def test_include_exclude_patterns_that_match_nothing_name_the_parts(room):
    with pytest.raises(SceneError, match=r"mesh\[0\]\.exclude: pattern 'Dor\*' matches no part"):
        room_scene(room, extra='exclude = ["Dor*"]', name="typo")
    scene = room_scene(room, extra='include = ["Floor", "Wall_*"]', name="inc")
    assert len(scene.meshes[0].info["parts"]) == 3
    with pytest.raises(SceneError, match=r"mesh\[0\]\.scale: unknown unit 'yard'"):
        room_scene(room, scale='"yard"', name="yard")
    # The same room given as a factor instead of a unit name.
    by_factor = room_scene(room, scale=str(INCH), name="factor")
    np.testing.assert_allclose(by_factor.bounds(), room_scene(room).bounds(), atol=1e-9)


# --- scans ----------------------------------------------------------------------------------


def scan_world() -> list[trimesh.Trimesh]:
    """A floor with a 0.10 m step up onto a raised slab, and a crate to walk around."""
    return [
        box([1.25, 0.0, -0.05], [3.5, 2.0, 0.1]),
        box([2.5, 0.0, 0.05], [1.0, 2.0, 0.1]),
        box([1.2, 0.55, 0.25], [0.4, 0.5, 0.5]),
    ]


def scan_scene(folder, file: str, keys: str = "") -> object:
    toml = folder / "scan.toml"
    toml.write_text(
        "[scene]\nstart = {position = [0.0, 0.0, 0.28]}\ngoal = {position = [2.6, 0.0, 0.38]}\n"
        f'[[scan]]\nname = "site"\nfile = "{file}"\n{keys}\n'
    )
    return load_scene(toml)


def test_ply_scan_with_outliers_becomes_a_floor_the_robot_walks(tmp_path):
    pts, stray = sampled_scan(scan_world(), 80000, noise=0.005, outliers=300)
    trimesh.PointCloud(pts).export(tmp_path / "site.ply")
    scene = scan_scene(
        tmp_path,
        "site.ply",
        'regions = [{min = [2.0, -1.0], max = [3.0, 1.0], terrain = "grass"}]',
    )
    names = {m.name: m for m in scene.meshes}
    assert set(names) == {"site", "site/grass"} and names["site/grass"].terrain == "grass"
    info = names["site"].info
    assert info["points"] == len(pts) and info["outliers"] >= 0.9 * stray.sum()
    with Session(scene, autoplan=False) as session:
        world = session.world
        # The floor is where the points say (mean height of each top voxel), not half a voxel
        # off, also exactly on a voxel boundary (x = 0.5).
        z = world.surface.height_below(np.array([[0.5, 0.0, 0.5], [0.33, 0.2, 0.5]]), 1.0)
        np.testing.assert_allclose(z, 0.0, atol=0.01)
        z = world.surface.height_below(np.array([[2.6, 0.1, 0.6]]), 1.0)
        np.testing.assert_allclose(z, 0.1, atol=0.01)
        # No stray point survives as an obstacle in the air.
        air = world.spec.world_to_index(np.array([[1.0, 0.0, 0.35], [0.0, 0.0, 0.6]]))
        assert not any(world.occupied[tuple(i)] for i in air)
        result = session.learn(1)
        assert result.iterations[-1].reached_goal
        path = np.array([s.position for s in session.snapshot().result.states])
        # Around the crate, not through it.
        crate = (np.abs(path[:, 0] - 1.2) < 0.2) & (np.abs(path[:, 1] - 0.55) < 0.25)
        assert not crate.any()


def test_scan_voxels_survive_voxelizing_the_surface_again(tmp_path):
    from hyperguider.mapping import GridSpec, voxelize
    from hyperguider.scene._scan import bin_points, voxel_surface

    pts, _ = sampled_scan(scan_world(), 30000, noise=0.01, outliers=0, seed=3)
    binned = bin_points(pts, 0.05)
    keys, heights = binned.keys, binned.heights
    mesh = voxel_surface(keys, heights, 0.05)
    lo = keys.min(axis=0) - 2
    spec = GridSpec((lo[0] * 0.05, lo[1] * 0.05, (lo[2] - 0.5) * 0.05), 0.05, (100, 60, 30))
    occ = voxelize(mesh, 0.05, spec=spec).occupied
    want = np.zeros_like(occ)
    want[tuple((keys - lo).T)] = True
    np.testing.assert_array_equal(occ, want)  # every scan voxel again, and nothing else


@pytest.mark.parametrize("snap", [True, False])
def test_a_noisy_scan_floor_has_no_bumps_and_a_real_3_cm_step_stays(tmp_path, snap):
    # 1 cm noise spreads a floor at z = 0 across the voxel boundary at 2.5 cm: without
    # snapping, the few points above it occupy one-voxel bumps whose tops stand ~3 cm up.
    rng = np.random.default_rng(5)
    xy = rng.uniform((-0.5, -1.0), (3.0, 1.0), (200000, 2))
    z = np.where(xy[:, 0] > 1.2, 0.03, 0.0) + rng.normal(0.0, 0.01, len(xy))
    trimesh.PointCloud(np.column_stack([xy, z])).export(tmp_path / "site.ply")
    mesh = scan_scene(tmp_path, "site.ply", f"snap_surfaces = {str(snap).lower()}").meshes[0]
    v = mesh.mesh.vertices
    inner = np.abs(v[:, 1]) < 0.9
    centre = inner & (v[:, 0] > -0.4) & (v[:, 0] < 1.0)
    step = inner & (v[:, 0] > 1.4) & (v[:, 0] < 2.9)
    if not snap:
        assert v[centre, 2].max() > 0.025  # the bumps this fixes
        return
    assert mesh.info["snapped_voxels"] > 0
    assert v[centre, 2].max() < 0.01  # the floor: no top above the noise band
    z = v[step, 2]
    assert np.median(z[z > 0.026]) == pytest.approx(0.03, abs=0.002)  # the tread's tops
    assert z.min() > 0.02 and z.max() < 0.045  # one box a column, from 2.5 cm, no bumps


def test_las_scan_with_height_crop_is_planned_end_to_end(tmp_path):
    """A LAS scan whose low ceiling (0.45 m, below go1's clearance) is cropped away."""
    ceiling = box([1.25, 0.0, 0.45], [3.5, 2.0, 0.02])
    pts, _ = sampled_scan([*scan_world()[:2], ceiling], 60000, noise=0.004, outliers=0)
    write_las(tmp_path / "site.las", pts)
    scene = scan_scene(tmp_path, "site.las", "crop_z = [-1.0, 0.4]")
    info = scene.meshes[0].info
    assert info["points"] == len(pts) and info["cropped"] > 0.1 * len(pts)
    assert scene.bounds()[1, 2] < 0.4
    with Session(scene, autoplan=False) as session:
        assert session.learn(1).iterations[-1].reached_goal


def test_csv_points_with_a_header_are_read(tmp_path):
    pts = np.random.default_rng(1).uniform(-1, 1, (50, 3))
    np.savetxt(tmp_path / "p.csv", pts, delimiter=",", header="x,y,z", comments="")
    np.testing.assert_allclose(read_points(tmp_path / "p.csv"), pts, atol=1e-12)


def test_a_start_next_to_a_wall_is_moved_with_a_notice_in_metres():
    data = {
        "scene": {
            "ground": {"min": [-1, -1], "max": [3, 1]},
            "start": {"position": [0.05, 0.0, 0.28]},
            "goal": {"position": [2.0, 0.0, 0.28]},
        },
        "box": [{"center": [-0.25, 0.0, 0.5], "size": [0.5, 2.0, 1.0]}],
    }
    scene = scene_from_dict(data, source="<wall>", base_dir=None)
    notes = []
    with Session(scene, autoplan=False) as session:
        session.subscribe(lambda ev: notes.append(ev) if isinstance(ev, OperatorNotice) else 0)
        session.plan_global()
        session.plan_global()  # the same state: said once
        # A drag's preview through poses next to the wall says nothing (nobody chose them).
        start = session.state.start
        for dx in (0.01, 0.02, 0.03):
            session.set_start(start.xyz + np.array([dx, 0.0, 0.0]), start.yaw, preview=True)
        assert session.wait(60)
    assert len(notes) == 1, notes
    text = notes[0].message
    assert text.startswith("start moved ") and " m to the nearest standable cell" in text
    moved = float(text.split()[2])
    assert 0.04 < moved < 0.5


def test_scene_info_on_a_bare_file_guesses_the_up_axis_and_the_units(room, capsys):
    """Before any scene file is written: the room as it comes (z up, unit 1) looks upside
    down and 197 m long; scene-info says '-y' and inches; with them it looks right."""
    assert main(["scene-info", str(room / "room.dae")]) == 0
    out = capsys.readouterr().out
    assert "up axis guess: '-y'" in out and "maybe inches" in out
    assert "try up_axis = '-y'" in out
    assert main(["scene-info", str(room / "room.dae"), "--up-axis=-y", "--scale", "in"]) == 0
    out = capsys.readouterr().out
    assert "warnings  none" in out and "(5.00 x 2.00 x 2.10 m)" in out
    assert "up axis guess" not in out and "plausible in metres" in out


def test_gltf_nodes_and_obj_groups_can_be_left_out(tmp_path):
    """glTF keeps node and mesh names through trimesh's scene graph (with parents), OBJ its
    groups (`g`); in both the door goes with `exclude`."""
    parts = room_parts()
    gltf = trimesh.Scene()
    gltf.add_geometry(parts["Floor"], node_name="House", geom_name="floor_mesh")
    for name in ("Wall_South", "Wall_North", "Door_Leaf"):
        gltf.add_geometry(parts[name], node_name=name, geom_name=f"{name}_mesh",
                          parent_node_name="House")  # fmt: skip
    gltf.export(tmp_path / "room.glb")
    lines, base = [], 1
    for name, mesh in parts.items():
        lines.append(f"g {name}")
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in mesh.vertices]
        lines += [f"f {a + base} {b + base} {c + base}" for a, b, c in mesh.faces]
        base += len(mesh.vertices)
    (tmp_path / "room.obj").write_text("\n".join(lines) + "\n")
    for file in ("room.glb", "room.obj"):
        toml = tmp_path / f"{file}.toml"
        toml.write_text(POSES + f'[[mesh]]\nfile = "{file}"\nexclude = ["Door*"]\n')
        scene = load_scene(toml)
        info = scene.meshes[0].info
        assert len(info["parts"]) == 3 and len(info["excluded"]) == 1, info
        assert "Door_Leaf" in info["excluded"][0]
        walls = trimesh.util.concatenate([parts[n] for n in parts if n != "Door_Leaf"])
        assert scene.meshes[0].mesh.area == pytest.approx(walls.area, rel=1e-6)
