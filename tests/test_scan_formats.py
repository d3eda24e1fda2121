"""The scans and maps users already have as `[[scan]]` sources: E57 surveys (several scans
placed by their poses), PCD (ascii, binary, binary_compressed), PointCloud2 in ROS 2 bags and
MCAP files (a topic, a time window, /tf), and OctoMap `.bt` files. Each is written here with
its own library (PCD also by hand), placed in a small scene and planned through; bad files
give one-line errors naming the file and the key."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
import trimesh
from _scene_files import box, sampled_scan

from hyperguider.errors import SceneError
from hyperguider.scene import load_scene
from hyperguider.scene._scan_formats import read_cloud
from hyperguider.scene._schema import Context
from hyperguider.session import Session

CRATE = ((0.7, 0.25), (0.15, 0.25))
"""(centre, half extents) in x, y of the crate the path must go round."""
BOUNDS = [[-0.3, -0.5, -0.1], [1.7, 0.5, 0.4]]
"""The site's bounds, m."""


def site() -> list[trimesh.Trimesh]:
    """A 2 x 1 m floor (top at z = 0) and a 0.4 m crate on its +y half."""
    (cx, cy), (hx, hy) = CRATE
    return [box([0.7, 0.0, -0.05], [2.0, 1.0, 0.1]), box([cx, cy, 0.2], [2 * hx, 2 * hy, 0.4])]


def site_points(n: int = 20000, seed: int = 0) -> np.ndarray:
    pts, _ = sampled_scan(site(), n, noise=0.003, outliers=0, seed=seed)
    return pts


def scene_with(folder, keys: str, start_z: float = 0.28):
    toml = folder / "site.toml"
    toml.write_text(
        f"[scene]\nstart = {{position = [0.0, -0.2, {start_z}]}}\n"
        f"goal = {{position = [1.45, 0.2, {start_z}]}}\n[[scan]]\nname = \"site\"\n{keys}\n"
    )
    return load_scene(toml)


def plans_round_the_crate(scene, floor: float = 0.0) -> None:
    """The floor is where the points say, and the global path reaches the goal round the
    crate (never over it)."""
    with Session(scene, autoplan=False) as session:
        world = session.world
        z = world.surface.height_below(np.array([[0.2, -0.3, 0.5], [1.3, 0.3, 0.5]]), 1.0)
        np.testing.assert_allclose(z, floor, atol=0.015)
        plan = session.plan_global()
        assert not plan.partial
        xy = world.spec.index_to_world(plan.cells)[:, :2]
        np.testing.assert_allclose(xy[-1], [1.45, 0.2], atol=0.06)
        (cx, cy), (hx, hy) = CRATE
        assert not np.any((np.abs(xy[:, 0] - cx) < hx) & (np.abs(xy[:, 1] - cy) < hy))


def one_line_error(match: str, fn, *args) -> str:
    with pytest.raises(SceneError, match=match) as info:
        fn(*args)
    text = str(info.value)
    assert "\n" not in text and "site.toml: scan[0]." in text, text
    return text


# --- E57 -------------------------------------------------------------------------------------


def quat_wxyz(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def write_e57(file, clouds: list[tuple[np.ndarray, float, np.ndarray]]) -> None:
    """One scan per (world points, scanner yaw, scanner position): each is written in its
    scanner's frame with that pose, as a terrestrial scanner's set-ups are."""
    import pye57

    out = pye57.E57(str(file), mode="w")
    for i, (pts, yaw, where) in enumerate(clouds):
        rot = trimesh.transformations.rotation_matrix(yaw, [0, 0, 1])[:3, :3]
        local = (pts - where) @ rot  # scanner <- world
        data = {f"cartesian{a}": local[:, k] for k, a in enumerate("XYZ")}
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
    )
    # The survey frame is 2 m off the scene's; the entry's position puts it back.
    shifted = pts + [2.0, 0.0, 0.0]
    write_e57(tmp_path / "shifted.e57", [(shifted, 0.3, np.array([2.0, 0.0, 1.0]))])
    scene = scene_with(tmp_path, 'file = "survey.e57"')
    info = scene.meshes[0].info
    assert [s["name"] for s in info["scans"]] == ["setup 0", "setup 1"]
    assert info["points"] == len(pts) and "2 E57 scans" in info["source"]
    got, _ = read_cloud(Context("t"), "scan[0]", tmp_path / "survey.e57", {}, 0.05)
    np.testing.assert_allclose(got, np.vstack([pts[left], pts[~left]]), atol=1e-6)  # float32
    np.testing.assert_allclose(scene.bounds(), BOUNDS, atol=0.06)
    moved = scene_with(tmp_path, 'file = "shifted.e57"\nposition = [-2.0, 0.0, 0.0]')
    np.testing.assert_allclose(moved.bounds(), scene.bounds(), atol=1e-6)
    plans_round_the_crate(scene)


def test_e57_errors_name_the_file_and_the_key(tmp_path, monkeypatch):
    write_e57(tmp_path / "good.e57", [(site_points(500), 0.0, np.zeros(3))])
    data = (tmp_path / "good.e57").read_bytes()
    (tmp_path / "cut.e57").write_bytes(data[: len(data) // 2])
    text = one_line_error(r"scan\[0\]\.file: cannot read E57 .*cut\.e57", scene_with, tmp_path,
                          'file = "cut.e57"')  # fmt: skip
    assert str(tmp_path / "cut.e57") in text
    one_line_error(r"scan\[0\]\.file: no such scan file: .*gone\.e57", scene_with, tmp_path,
                   'file = "gone.e57"')  # fmt: skip
    one_line_error(r"scan\[0\]\.topic: only a ROS 2 bag or MCAP file has topics", scene_with,
                   tmp_path, 'file = "good.e57"\ntopic = "/points"')  # fmt: skip
    monkeypatch.setitem(sys.modules, "pye57", None)  # as if the `scan` extra were missing
    one_line_error(
        r"scan\[0\]\.file: reading E57 needs the optional package 'pye57': "
        r"pip install 'hyperguider\[scan\]'",
        scene_with,
        tmp_path,
        'file = "good.e57"',
    )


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
    one_line_error(r"scan\[0\]\.file: PCD .*flat\.pcd has no field 'z' \(fields: x, y\)",
                   scene_with, tmp_path, 'file = "flat.pcd"')  # fmt: skip
    write_pcd(tmp_path / "good.pcd", pts, "binary")
    data = (tmp_path / "good.pcd").read_bytes()
    (tmp_path / "cut.pcd").write_bytes(data[: -16 * 100])  # 100 whole points short
    one_line_error(r"scan\[0\]\.file: PCD .*cut\.pcd holds 300 of the 400 points",
                   scene_with, tmp_path, 'file = "cut.pcd"')  # fmt: skip
    (tmp_path / "odd.pcd").write_bytes(data[:-7])
    one_line_error(r"scan\[0\]\.file: cannot read PCD .*odd\.pcd", scene_with, tmp_path,
                   'file = "odd.pcd"')  # fmt: skip
