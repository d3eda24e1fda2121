"""The scans and maps users already have as `[[scan]]` sources: E57 surveys (several scans
placed by their poses), PCD (ascii, binary, binary_compressed) and OctoMap `.bt` files (ROS 2
bags and MCAP: test_scan_ros.py). Each is written here with its own library (PCD also by
hand), placed in a small scene and planned through; bad files give one-line errors naming the
file and the key, and a missing optional package is named."""

from __future__ import annotations

import math
import re
import sys

import numpy as np
import pytest
import trimesh
from _scan_site import (
    BOUNDS,
    CRATE,
    one_line_error,
    plans_round_the_crate,
    quat_wxyz,
    scene_with,
    site_points,
)

from hyperguider.scene._scan_formats import read_cloud
from hyperguider.scene._schema import Context

# --- E57 -------------------------------------------------------------------------------------


def write_e57(file, clouds: list[tuple[np.ndarray, float, np.ndarray]], invalid: int = 0) -> None:
    """One scan per (world points, scanner yaw, scanner position): each is written in its
    scanner's frame with that pose, as a terrestrial scanner's set-ups are. Each scan also
    gets `invalid` points in the air flagged in cartesianInvalidState (no return)."""
    import pye57

    out = pye57.E57(str(file), mode="w")
    for i, (pts, yaw, where) in enumerate(clouds):
        rot = trimesh.transformations.rotation_matrix(yaw, [0, 0, 1])[:3, :3]
        air = np.random.default_rng(i).uniform([0, -0.4, 0.6], [1.4, 0.4, 1.0], (invalid, 3))
        local = (np.vstack([pts, air]) - where) @ rot  # scanner <- world
        data = {f"cartesian{a}": local[:, k] for k, a in enumerate("XYZ")}
        data["cartesianInvalidState"] = np.r_[np.zeros(len(pts)), np.ones(invalid)].astype(np.int8)
        out.write_scan_raw(data, name=f"setup {i}", rotation=quat_wxyz(yaw), translation=where)
    out.close()


def test_e57_survey_of_two_scans_each_placed_by_its_pose_is_planned(tmp_path):
    pts = site_points()
    left = pts[:, 0] < 0.7
    write_e57(
        tmp_path / "survey.e57",
        [
            (pts[left], math.radians(75), np.array([0.0, -0.4, 1.5])),
            (pts[~left], math.radians(-130), np.array([1.6, 0.5, 1.4])),
        ],
        invalid=200,  # left out, or the air above the floor would be full of obstacles
    )
    # A georeferenced survey: the set-up's pose in a national grid (a UTM northing of 5.4e6 m,
    # past the 1e6 m other keys may hold), its points small around it; position brings it back.
    grid = np.array([512300.0, 5401200.0, 231.5])
    write_e57(tmp_path / "shifted.e57", [(pts + grid, 0.3, grid + [0.5, 0.0, 1.0])])
    scene = scene_with(tmp_path, 'file = "survey.e57"')
    info = scene.meshes[0].info
    assert [s["name"] for s in info["scans"]] == ["setup 0", "setup 1"]
    assert info["points"] == len(pts) and "2 E57 scans" in info["source"]
    got, _ = read_cloud(Context("t"), "scan[0]", tmp_path / "survey.e57", {}, 0.05)
    np.testing.assert_allclose(got, np.vstack([pts[left], pts[~left]]), atol=1e-6)  # float32
    np.testing.assert_allclose(scene.bounds(), BOUNDS, atol=0.06)
    moved = scene_with(tmp_path, 'file = "shifted.e57"\nposition = [-512300, -5401200, -231.5]')
    np.testing.assert_allclose(moved.bounds(), scene.bounds(), atol=1e-6)
    one_line_error(
        r"scan\[0\]\.position\[1\]: must be at most 1e\+08",
        scene_with,
        tmp_path,
        'file = "shifted.e57"\nposition = [0, -2e8, 0]',
    )
    plans_round_the_crate(scene)


def test_e57_errors_name_the_file_and_the_key(tmp_path):
    write_e57(tmp_path / "good.e57", [(site_points(500), 0.0, np.zeros(3))])
    data = (tmp_path / "good.e57").read_bytes()
    (tmp_path / "cut.e57").write_bytes(data[: len(data) // 2])
    text = one_line_error(
        r"scan\[0\]\.file: cannot read E57 .*cut\.e57", scene_with, tmp_path, 'file = "cut.e57"'
    )
    assert str(tmp_path / "cut.e57") in text
    one_line_error(
        r"scan\[0\]\.file: no such scan file: .*gone\.e57",
        scene_with,
        tmp_path,
        'file = "gone.e57"',
    )
    one_line_error(
        r"scan\[0\]\.topic: only a ROS 2 bag or MCAP file has topics",
        scene_with,
        tmp_path,
        'file = "good.e57"\ntopic = "/points"',
    )


@pytest.mark.parametrize(
    ("suffix", "module", "what"),
    [
        (".e57", "pye57", "E57"),
        (".pcd", "pypcd4", "PCD"),
        (".bt", "pyoctomap", "OctoMap"),
        (".mcap", "rosbags", "a ROS 2 bag or MCAP file"),
    ],
)
def test_a_missing_extra_is_named_in_a_one_line_error(tmp_path, monkeypatch, suffix, module, what):
    (tmp_path / f"site{suffix}").write_bytes(b"anything")
    for name in [m for m in sys.modules if m == module or m.startswith(module + ".")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, module, None)  # as if the `scan` extra were not installed
    match = (
        rf"scan\[0\]\.file: site{re.escape(suffix)}: reading {what} needs the optional "
        rf"package '{module}': pip install 'hyperguider\[scan\]'"
    )
    one_line_error(match, scene_with, tmp_path, f'file = "site{suffix}"')


# --- PCD -------------------------------------------------------------------------------------


def write_pcd(file, pts: np.ndarray, encoding: str) -> None:
    """A PCD of x, y, z and an intensity channel (zeros: binary_compressed data compresses)."""
    from pypcd4 import Encoding, PointCloud

    fields = ("x", "y", "z", "intensity")
    cols = np.column_stack([pts, np.zeros(len(pts))]).astype(np.float32)
    cloud = PointCloud.from_points(cols, fields, (np.float32,) * 4)
    cloud.save(file, encoding=Encoding(encoding))
    assert f"DATA {encoding}\n".encode() in file.read_bytes()[:400]


@pytest.mark.parametrize("encoding", ["ascii", "binary", "binary_compressed"])
def test_pcd_encodings_read_back_every_point(tmp_path, encoding):
    pts = site_points(3000, seed=2)
    write_pcd(tmp_path / "site.pcd", pts, encoding)
    got, info = read_cloud(Context("t"), "scan[0]", tmp_path / "site.pcd", {}, 0.05)
    np.testing.assert_allclose(got, pts, atol=1e-5)
    assert info["encoding"] == encoding


def test_hand_written_pcd_with_a_viewpoint_is_placed_through_it_and_planned(tmp_path):
    """An ascii PCD written by hand: the points in the sensor's frame, the sensor's pose in
    VIEWPOINT (tx ty tz qw qx qy qz), as PCL keeps a single scan."""
    pts = site_points()
    yaw, where = math.radians(40), np.array([0.5, -0.3, 0.6])
    rot = trimesh.transformations.rotation_matrix(yaw, [0, 0, 1])[:3, :3]
    local = (pts - where) @ rot
    q = quat_wxyz(yaw)
    header = (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\n"
        "TYPE F F F\nCOUNT 1 1 1\n"
        f"WIDTH {len(pts)}\nHEIGHT 1\nVIEWPOINT {' '.join(map(str, [*where, *q]))}\n"
        f"POINTS {len(pts)}\nDATA ascii\n"
    )
    body = "\n".join(" ".join(f"{v:.6f}" for v in p) for p in local)
    (tmp_path / "scan.pcd").write_text(header + body + "\n")
    scene = scene_with(tmp_path, 'file = "scan.pcd"')
    assert "viewpoint applied" in scene.meshes[0].info["source"]
    np.testing.assert_allclose(scene.bounds(), BOUNDS, atol=0.06)
    plans_round_the_crate(scene)


def test_pcd_errors_name_the_file_and_the_field(tmp_path):
    pts = site_points(400)
    from pypcd4 import PointCloud

    PointCloud.from_points(pts[:, :2].astype(np.float32), ("x", "y"), (np.float32,) * 2).save(
        tmp_path / "flat.pcd"
    )
    one_line_error(
        r"scan\[0\]\.file: PCD .*flat\.pcd has no field 'z' \(fields: x, y\)",
        scene_with,
        tmp_path,
        'file = "flat.pcd"',
    )
    write_pcd(tmp_path / "good.pcd", pts, "binary")
    data = (tmp_path / "good.pcd").read_bytes()
    (tmp_path / "cut.pcd").write_bytes(data[: -16 * 100])  # 100 whole points short
    one_line_error(
        r"scan\[0\]\.file: PCD .*cut\.pcd holds 300 of the 400 points",
        scene_with,
        tmp_path,
        'file = "cut.pcd"',
    )
    (tmp_path / "odd.pcd").write_bytes(data[:-7])
    one_line_error(
        r"scan\[0\]\.file: cannot read PCD .*odd\.pcd", scene_with, tmp_path, 'file = "odd.pcd"'
    )


# --- OctoMap ---------------------------------------------------------------------------------


def write_octomap(file, resolution: float = 0.05) -> int:
    """The site as an OctoMap: a floor layer of occupied cells (centres at z = -0.025), the
    crate as cells that the tree prunes into larger leaves, and free cells in the air above
    the floor (as ray casting leaves them). Returns the number of occupied cells set."""
    import pyoctomap

    tree = pyoctomap.OcTree(resolution)
    r = resolution
    xs = np.arange(-0.3 + r / 2, 1.7, r)
    ys = np.arange(-0.5 + r / 2, 0.5, r)
    cells = [(x, y, -r / 2) for x in xs for y in ys]
    (cx, cy), (hx, hy) = CRATE
    crate = [
        (x, y, z)
        for x in np.arange(cx - hx + r / 2, cx + hx, r)
        for y in np.arange(cy - hy + r / 2, cy + hy, r)
        for z in np.arange(r / 2, 0.4, r)
    ]
    for p in cells + crate:
        tree.updateNode(np.array(p), True)
    for x in xs[::3]:
        tree.updateNode(np.array([x, -0.3, 0.3]), False)
    tree.updateInnerOccupancy()
    assert tree.writeBinary(str(file))
    return len(cells) + len(crate)


def test_octomap_occupied_leaves_become_the_floor_and_crate_and_are_planned(tmp_path):
    cells = write_octomap(tmp_path / "site.bt")
    scene = scene_with(tmp_path, 'file = "site.bt"', start_z=0.26)
    info = scene.meshes[0].info
    # Pruned leaves fill every scene voxel they cover: as many points as occupied cells.
    assert info["leaves"] < cells and info["points"] == cells and info["resolution"] == 0.05
    np.testing.assert_allclose(scene.bounds(), BOUNDS, atol=0.06)
    # Free leaves (the air at z = 0.3) give no points: everything up there is the crate.
    pts, _ = read_cloud(Context("t"), "scan[0]", tmp_path / "site.bt", {}, 0.05)
    (cx, cy), (hx, hy) = CRATE
    high = pts[pts[:, 2] > 0.1]
    assert len(high) and np.all((np.abs(high[:, 0] - cx) < hx) & (np.abs(high[:, 1] - cy) < hy))
    plans_round_the_crate(scene, floor=-0.025)


def test_octomap_errors_name_the_file(tmp_path):
    write_octomap(tmp_path / "good.bt")
    data = (tmp_path / "good.bt").read_bytes()
    (tmp_path / "cut.bt").write_bytes(data[: len(data) // 2])
    one_line_error(
        r"scan\[0\]\.file: .*cut\.bt is not a complete OctoMap binary \(\.bt\) file",
        scene_with,
        tmp_path,
        'file = "cut.bt"',
    )
    import pyoctomap

    empty = pyoctomap.OcTree(0.05)
    empty.updateNode(np.array([0.0, 0.0, 0.0]), False)
    assert empty.writeBinary(str(tmp_path / "free.bt"))
    one_line_error(
        r"scan\[0\]\.file: OctoMap .*free\.bt has no occupied leaf",
        scene_with,
        tmp_path,
        'file = "free.bt"',
    )
