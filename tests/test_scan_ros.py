"""PointCloud2 from ROS 2 recordings as a `[[scan]]` source: a robot's walk written as a bag
folder and as a bare MCAP (the clouds in the sensor's frame, /tf between them), read back
through /tf into map, a time window that leaves out a passer-by, planned through; empty
topics, unknown frames, bad fields and cut files give one-line errors naming the key."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from _scan_site import one_line_error, plans_round_the_crate, scene_with, site_points
from _scene_files import box, sampled_scan

from hyperguider.scene._scan_formats import read_cloud
from hyperguider.scene._schema import Context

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


def test_scene_info_reads_a_bare_bag_folder(tmp_path, capsys):
    from hyperguider.cli import main

    bag = write_bag(tmp_path / "walk", walk_messages(site_points(4000), late_wall=False))
    assert main(["scene-info", str(bag), "--no-maps"]) == 0
    out = capsys.readouterr().out
    assert "from 4,000 points of" in out and "3 PointCloud2 on /points, in frame 'map'" in out
