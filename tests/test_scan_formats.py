"""The scans and maps users already have as `[[scan]]` sources: E57 surveys (several scans
placed by their poses), PCD (ascii, binary, binary_compressed), PointCloud2 in ROS 2 bags and
MCAP files (a topic, a time window, /tf), and OctoMap `.bt` files. Each is written here with
its own library (PCD also by hand), placed in a small scene and planned through; bad files
give one-line errors naming the file and the key."""

from __future__ import annotations

import math
import re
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
        f'goal = {{position = [1.45, 0.2, {start_z}]}}\n[[scan]]\nname = "site"\n{keys}\n'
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


# --- PointCloud2 in ROS 2 bags and MCAP ------------------------------------------------------

T0 = 1_700_000_000 * 10**9
"""The recording's first stamp, ns."""

WALK = [(0.0, 0.0), (1.0, 0.7), (2.0, 1.4), (3.0, 1.4)]
"""(time s, x m) of base_link in odom: /tf samples of a robot walking along the floor."""

ODOM = np.array([0.1, 0.0, 0.0])
"""map <- odom (on /tf_static)."""

LIDAR_YAW, LIDAR_AT = math.pi / 2, np.array([0.2, 0.0, 0.5])
"""base_link <- lidar (on /tf_static): the sensor turned 90 degrees, 0.5 m up."""


def _ros():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _stamp(T, ns: int):
    return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def tf_msg(T, ns: int, pairs) -> object:
    """A TFMessage of (parent, child, translation, yaw) transforms stamped `ns`."""
    out = []
    for parent, child, xyz, yaw in pairs:
        out.append(
            T["geometry_msgs/msg/TransformStamped"](
                header=T["std_msgs/msg/Header"](stamp=_stamp(T, ns), frame_id=parent),
                child_frame_id=child,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
                    rotation=T["geometry_msgs/msg/Quaternion"](
                        x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
                    ),
                ),
            )
        )
    return T["tf2_msgs/msg/TFMessage"](transforms=out)


def cloud_msg(T, ns: int, frame: str, pts: np.ndarray, fields="xyz", cut: int = 0) -> object:
    """A PointCloud2 of float32 fields (x, y, z, then padding to 16 bytes a point)."""
    PF = T["sensor_msgs/msg/PointField"]
    data = np.zeros((len(pts), 4), np.float32)
    data[:, : len(fields)] = pts[:, : len(fields)]
    raw = np.frombuffer(data.tobytes(), np.uint8)
    return T["sensor_msgs/msg/PointCloud2"](
        header=T["std_msgs/msg/Header"](stamp=_stamp(T, ns), frame_id=frame),
        height=1,
        width=len(pts),
        fields=[PF(name=f, offset=4 * i, datatype=7, count=1) for i, f in enumerate(fields)],
        is_bigendian=False,
        point_step=16,
        row_step=16 * len(pts),
        data=raw[: len(raw) - cut],
        is_dense=True,
    )


def base_x(t: float) -> float:
    return float(np.interp(t, [w[0] for w in WALK], [w[1] for w in WALK]))


def map_from_lidar(t: float) -> np.ndarray:
    m = trimesh.transformations.rotation_matrix(LIDAR_YAW, [0, 0, 1])
    m[:3, 3] = LIDAR_AT + [base_x(t), 0.0, 0.0] + ODOM
    return m


def walk_messages(pts: np.ndarray, late_wall: bool = True, cloud_frame: str = "lidar"):
    """(topic, type, log ns, message) of a robot walking the site: /tf_static, /tf at the
    WALK samples, and clouds between them (the sensor's view at t, in its own frame: each
    point seen from where the sensor was); with `late_wall`, a cloud at 3.5 s of a wall
    across the floor (a person passing) that a time window leaves out."""
    T = _ros().types
    out = [
        (
            "/tf_static",
            "tf2_msgs/msg/TFMessage",
            T0,
            tf_msg(
                T, T0, [("map", "odom", ODOM, 0.0), ("base_link", "lidar", LIDAR_AT, LIDAR_YAW)]
            ),
        ),
    ]
    for t, x in WALK:
        ns = T0 + int(t * 1e9)
        msg = tf_msg(T, ns, [("odom", "base_link", (x, 0.0, 0.0), 0.0)])
        out.append(("/tf", "tf2_msgs/msg/TFMessage", ns, msg))
    views = [
        (0.25, pts[:, 0] < 0.5),
        (1.5, (pts[:, 0] >= 0.5) & (pts[:, 0] < 1.2)),
        (2.2, pts[:, 0] >= 1.2),
    ]
    if late_wall:
        wall = sampled_scan([box([0.7, 0.0, 0.3], [0.1, 1.0, 0.6])], 2000, noise=0, outliers=0)
        views.append((3.5, None, wall[0]))
    for view in views:
        t = view[0]
        world = pts[view[1]] if view[1] is not None else view[2]
        local = trimesh.transform_points(world, np.linalg.inv(map_from_lidar(t)))
        ns = T0 + int(t * 1e9)
        out.append(
            ("/points", "sensor_msgs/msg/PointCloud2", ns, cloud_msg(T, ns, cloud_frame, local))
        )
    return out


def write_bag(folder, messages, storage: str = "sqlite3", empty: tuple = ()):
    """A ROS 2 bag (version 8, as the export writes) of the messages; `empty` adds
    connections without messages."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = _ros()
    with Writer(folder, version=8, storage_plugin=getattr(StoragePlugin, storage.upper())) as w:
        conns = {}
        for topic, msgtype, ns, msg in messages:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=store)
            w.write(conns[topic], ns, store.serialize_cdr(msg, msgtype))
        for topic, msgtype in empty:
            w.add_connection(topic, msgtype, typestore=store)
    return folder


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_pointcloud2_walk_carried_by_tf_in_a_time_window_is_planned(tmp_path, storage):
    """A bag folder (sqlite3) and a bare .mcap file: the clouds, each in the sensor's frame
    at its own moment, are carried by /tf (interpolated between its samples) into map; the
    wall seen at 3.5 s lies outside `time` and does not block the way."""
    pts = site_points()
    bag = write_bag(tmp_path / "walk", walk_messages(pts), storage)
    if storage == "mcap":  # the .mcap alone, without the folder's metadata.yaml
        (tmp_path / "walk.mcap").write_bytes(next(bag.glob("*.mcap")).read_bytes())
        bag = tmp_path / "walk.mcap"
    got, info = read_cloud(
        Context("t"), "scan[0]", bag, {"topic": None, "time": [0, 3], "frame": None}, 0.05
    )
    order = np.concatenate(
        [
            np.flatnonzero(m)
            for m in (pts[:, 0] < 0.5, (pts[:, 0] >= 0.5) & (pts[:, 0] < 1.2), pts[:, 0] >= 1.2)
        ]
    )
    np.testing.assert_allclose(got, pts[order], atol=1e-5)  # float32 in the message
    assert info["frame"] == "map" and info["messages"] == 3 and info["cloud_frames"] == ["lidar"]
    scene = scene_with(tmp_path, f'file = "{bag.name}"\ntopic = "/points"\ntime = [0, 3]')
    assert "3 PointCloud2 on /points in 0-3 s, in frame 'map'" in scene.meshes[0].info["source"]
    plans_round_the_crate(scene)
    # The whole recording holds the wall: it closes the floor (crate on one side, wall across).
    walled = scene_with(tmp_path, f'file = "{bag.name}"')
    assert walled.meshes[0].info["messages"] == 4 and walled.bounds()[1, 2] > 0.55


def test_ros_errors_name_the_file_and_the_key(tmp_path):
    pts = site_points(2000)
    T = _ros().types
    msgs = walk_messages(pts, late_wall=False)
    write_bag(tmp_path / "walk", msgs, empty=[("/depth", "sensor_msgs/msg/PointCloud2")])
    cases = [
        (
            'topic = "/nope"',
            r"topic: walk has no topic /nope \(PointCloud2 topics: /depth, /points",
        ),
        ("", r"topic: walk has 2 PointCloud2 topics \(/depth, /points\): name one as topic"),
        ('topic = "/tf"', r"topic: /tf in walk is tf2_msgs/msg/TFMessage, not sensor_msgs/msg/Po"),
        ('topic = "/depth"', r"topic: walk has no message on /depth$"),
        ('topic = "/points"\ntime = [10, 20]', r"time: walk has no message on /points in 10-20 s"),
        ('topic = "/points"\ntime = [2, 1]', r"time: needs from < to, got \[2.0, 1.0\]"),
        ('topic = "/points"\nframe = "world"', r"frame: no frame 'world' in the /tf of walk \(fr"),
    ]
    for keys, match in cases:
        one_line_error(match, scene_with, tmp_path, f'file = "walk"\n{keys}')
    # A cloud frame /tf does not name, a cloud without z, a cloud cut short.
    write_bag(tmp_path / "camera", walk_messages(pts, False, cloud_frame="camera"))
    one_line_error(
        r"frame: camera: /points message at 0.250 s is in frame 'camera', which its "
        r"/tf does not name \(frames: base_link, lidar, map, odom\)",
        scene_with,
        tmp_path,
        'file = "camera"',
    )
    bad = [
        ("/tf_static", *msgs[0][1:]),
        ("/points", "sensor_msgs/msg/PointCloud2", T0, cloud_msg(T, T0, "lidar", pts, "xy")),
        ("/cut", "sensor_msgs/msg/PointCloud2", T0, cloud_msg(T, T0, "lidar", pts, cut=5)),
    ]
    write_bag(tmp_path / "bad", bad)
    one_line_error(
        r"topic: bad: /points message at 0.000 s: no field 'z' \(fields: x, y\)",
        scene_with,
        tmp_path,
        'file = "bad"\ntopic = "/points"',
    )
    one_line_error(
        r"topic: bad: /cut message at 0.000 s: 31995 bytes of data for 2000 points of "
        r"32000 \(truncated\)",
        scene_with,
        tmp_path,
        'file = "bad"\ntopic = "/cut"',
    )
    # A truncated .mcap; a folder that is no bag.
    write_bag(tmp_path / "m", msgs, "mcap")
    data = next((tmp_path / "m").glob("*.mcap")).read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    one_line_error(r"file: cannot read .*cut\.mcap", scene_with, tmp_path, 'file = "cut.mcap"')
    (tmp_path / "plain").mkdir()
    one_line_error(r"file: plain: not a point cloud", scene_with, tmp_path, 'file = "plain"')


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


def test_scene_info_reads_a_bare_bag_folder(tmp_path, capsys):
    from hyperguider.cli import main

    bag = write_bag(tmp_path / "walk", walk_messages(site_points(4000), late_wall=False))
    assert main(["scene-info", str(bag), "--no-maps"]) == 0
    out = capsys.readouterr().out
    assert "from 4,000 points of" in out and "3 PointCloud2 on /points, in frame 'map'" in out
