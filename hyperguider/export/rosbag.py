"""The plan as a ROS 2 bag (written with `rosbags`, no ROS install needed): paths, the joint
trajectory timed by the time law (planning.timing), footholds, obstacles, joint states, the
URDF, and every link's transform — moving joints on /tf once per state, fixed joints once on
/tf_static — so `ros2 bag play` + RViz replay the walking robot without a
robot_state_publisher (which on Humble and Jazzy takes the URDF only as a parameter, not from
a topic). Topics and the replay steps: docs/formats.md."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import ExportError
from ..view.footholds import footholds
from ._links import link_transforms, link_tree
from ._plan import (
    DEFAULT_SPEED,
    FRAME,
    PlanExport,
    check_prefix,
    path_yaws,
    prefixed_frame,
    prefixed_topic,
    quat_xyzw,
    require,
    state_stamps,
    yaw_quat_xyzw,
)

STORAGES = ("sqlite3", "mcap")
"""Storage plugins of the bag: sqlite3 (.db3, every ROS 2 distribution) or mcap."""

TYPESTORE = "ROS2_HUMBLE"
"""Message definitions written into the bag (the oldest supported LTS; the types used here are
unchanged in Jazzy)."""

BAG_VERSION = 8
"""rosbag2 metadata version. Humble writes 5, Iron 7, Jazzy and Kilted 9; each reads every
version up to its own, and 8 is the newest that Humble's and Iron's readers still parse:
from 9 on, `offered_qos_profiles` is a YAML list where they expect a YAML string of the
profiles. rosbags writes 8 or 9, so 8 is the one bag that all of Humble, Iron, Jazzy and
Kilted read."""

TOPICS = {
    "/robot_description": "std_msgs/msg/String",
    "/global_path": "nav_msgs/msg/Path",
    "/local_path": "nav_msgs/msg/Path",
    "/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "/footholds": "geometry_msgs/msg/PoseArray",
    "/obstacles": "visualization_msgs/msg/MarkerArray",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/joint_states": "sensor_msgs/msg/JointState",
}
"""Every topic the bag holds and its message type (unprefixed names)."""

LATCHED = (
    "/robot_description",
    "/global_path",
    "/local_path",
    "/joint_trajectory",
    "/footholds",
    "/obstacles",
    "/tf_static",
)
"""Topics written once at the start, offered transient-local (late subscribers get them)."""


def _qos(latched: bool):
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    zero = QosTime(0, 0)
    return Qos(
        QosHistory.KEEP_LAST,
        1 if latched else 100,
        QosReliability.RELIABLE,
        QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
        zero,
        zero,
        QosLiveliness.AUTOMATIC,
        zero,
        False,
    )


class _Msgs:
    """Message constructors from one typestore."""

    def __init__(self, typestore) -> None:
        self.ts = typestore
        self.T = typestore.types

    def time(self, ns: int):
        return self.T["builtin_interfaces/msg/Time"](
            sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000)
        )

    def duration(self, s: float):
        ns = int(round(s * 1e9))
        return self.T["builtin_interfaces/msg/Duration"](
            sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000
        )

    def header(self, ns: int, frame: str = FRAME):
        return self.T["std_msgs/msg/Header"](stamp=self.time(ns), frame_id=frame)

    def pose(self, xyz, xyzw):
        T = self.T
        x, y, z = (float(v) for v in xyz)
        qx, qy, qz, qw = (float(v) for v in xyzw)
        return T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=x, y=y, z=z),
            orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
        )

    def path(self, stamp: int, stamps, points, quats):
        T = self.T
        poses = [
            T["geometry_msgs/msg/PoseStamped"](header=self.header(t), pose=self.pose(p, q))
            for t, p, q in zip(stamps, points, quats, strict=True)
        ]
        return T["nav_msgs/msg/Path"](header=self.header(stamp), poses=poses)

    def transform(self, ns: int, parent: str, child: str, M: np.ndarray):
        """A TransformStamped from a 4x4 matrix."""
        T = self.T
        x, y, z = (float(v) for v in M[:3, 3])
        qx, qy, qz, qw = (float(v) for v in quat_xyzw(M[:3, :3]))
        return T["geometry_msgs/msg/TransformStamped"](
            header=self.header(ns, parent),
            child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
                rotation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
            ),
        )

    def color(self, r: float, g: float, b: float, a: float = 1.0):
        return self.T["std_msgs/msg/ColorRGBA"](r=r, g=g, b=b, a=a)

    def marker(self, stamp: int, ns: str, mid: int, mtype: int, pose, scale, color, points=()):
        T = self.T
        Marker = T["visualization_msgs/msg/Marker"]
        fields = Marker.__dataclass_fields__
        kwargs = dict(
            header=self.header(stamp),
            ns=ns,
            id=int(mid),
            type=int(mtype),
            action=0,
            pose=pose,
            scale=T["geometry_msgs/msg/Vector3"](x=scale[0], y=scale[1], z=scale[2]),
            color=color,
            lifetime=self.duration(0.0),
            frame_locked=False,
            points=[
                T["geometry_msgs/msg/Point"](x=float(a), y=float(b), z=float(c))
                for a, b, c in points
            ],
            colors=[],
            text="",
            mesh_resource="",
            mesh_use_embedded_materials=False,
        )
        if "texture_resource" in fields:  # fields added in later distributions
            kwargs.update(
                texture_resource="",
                texture=T["sensor_msgs/msg/CompressedImage"](
                    header=self.header(stamp), format="", data=np.zeros(0, np.uint8)
                ),
                uv_coordinates=[],
                mesh_file=T["visualization_msgs/msg/MeshFile"](
                    filename="", data=np.zeros(0, np.uint8)
                ),
            )
        return Marker(**kwargs)


def _obstacle_markers(m: _Msgs, plan: PlanExport, stamp: int):
    markers = []
    for oid, box in plan.obstacles:
        markers.append(
            m.marker(
                stamp,
                "virtual_boxes",
                oid,
                1,
                m.pose(box.center, yaw_quat_xyzw(box.yaw)),
                box.size,
                m.color(0.9, 0.35, 0.2, 0.8),
            )
        )
    mesh = plan.scene.combined_mesh()
    tris = np.asarray(mesh.vertices, dtype=float)[np.asarray(mesh.faces)].reshape(-1, 3)
    markers.append(
        m.marker(
            stamp,
            "scene",
            0,
            11,
            m.pose((0, 0, 0), (0, 0, 0, 1)),
            (1.0, 1.0, 1.0),
            m.color(0.7, 0.7, 0.72, 1.0),
            tris,
        )
    )
    return m.T["visualization_msgs/msg/MarkerArray"](markers=markers)


def write_rosbag(
    plan: PlanExport,
    path: str | os.PathLike[str],
    *,
    speed: float = DEFAULT_SPEED,
    storage: str = "sqlite3",
    start_ns: int | None = None,
    frame_prefix: str = "",
) -> Path:
    """Write the plan as a ROS 2 bag folder at `path` (which must not exist yet);
    `frame_prefix` ('plan/') goes before every robot frame and every topic but /tf and
    /tf_static, so the bag can play beside a running robot."""
    rosbag2 = require("rosbags.rosbag2", "ROS 2 bag")
    typesys = require("rosbags.typesys", "ROS 2 bag")
    if storage not in STORAGES:
        raise ExportError(f"bag storage must be one of {', '.join(STORAGES)}, got {storage!r}")
    prefix = check_prefix(frame_prefix)
    out = Path(path)
    if out.exists():
        raise ExportError(f"{out} already exists; a ROS 2 bag is a new folder")
    out.parent.mkdir(parents=True, exist_ok=True)
    t0, stamps, times = state_stamps(plan.robot, plan.states, speed, start_ns)
    ts = typesys.get_typestore(getattr(typesys.Stores, TYPESTORE))
    m = _Msgs(ts)
    T = m.T
    plugin = getattr(rosbag2.StoragePlugin, storage.upper())
    frame = lambda name: prefixed_frame(prefix, name)  # noqa: E731
    names = plan.joint_names
    positions = np.array([s.position for s in plan.states], dtype=float)
    quats = [quat_xyzw(s.rotation) for s in plan.states]
    joints = [np.asarray(s.joints, dtype=float).reshape(12) for s in plan.states]
    gp = plan.global_path.reshape(-1, 3)
    g_quats = [yaw_quat_xyzw(y) for y in path_yaws(gp, plan.start.yaw)]
    tree = link_tree(plan.robot)
    roots, rels = link_transforms(plan.robot, tree, plan.states)
    moving = [i for i, f in enumerate(tree.fixed) if not f]
    fixed = [i for i, f in enumerate(tree.fixed) if f]

    latched = {
        "/robot_description": T["std_msgs/msg/String"](data=Path(plan.robot.urdf_path).read_text()),
        "/global_path": m.path(t0, [t0] * len(gp), gp, g_quats),
        "/local_path": m.path(t0, stamps, positions, quats),
        "/joint_trajectory": T["trajectory_msgs/msg/JointTrajectory"](
            header=m.header(t0, frame(tree.root)),
            joint_names=names,
            points=[
                T["trajectory_msgs/msg/JointTrajectoryPoint"](
                    positions=q,
                    velocities=np.zeros(0),
                    accelerations=np.zeros(0),
                    effort=np.zeros(0),
                    time_from_start=m.duration(t),
                )
                for q, t in zip(joints, times, strict=True)
            ],
        ),
        "/footholds": T["geometry_msgs/msg/PoseArray"](
            header=m.header(t0),
            poses=[m.pose(p, (0, 0, 0, 1)) for _, _, p in footholds(plan.states)],
        ),
        "/obstacles": _obstacle_markers(m, plan, t0),
        "/tf_static": T["tf2_msgs/msg/TFMessage"](
            transforms=[
                m.transform(t0, frame(tree.parents[i]), frame(tree.links[i]), rels[0, i])
                for i in fixed
            ]
        ),
    }
    try:
        with rosbag2.Writer(out, version=BAG_VERSION, storage_plugin=plugin) as writer:
            conns = {
                topic: writer.add_connection(
                    prefixed_topic(prefix, topic),
                    msgtype,
                    typestore=ts,
                    offered_qos_profiles=[_qos(topic in LATCHED)],
                )
                for topic, msgtype in TOPICS.items()
            }
            for topic, msg in latched.items():
                writer.write(conns[topic], t0, ts.serialize_cdr(msg, TOPICS[topic]))
            for k, (stamp, j) in enumerate(zip(stamps, joints, strict=True)):
                tfs = [m.transform(stamp, FRAME, frame(tree.root), roots[k])]
                tfs += [
                    m.transform(stamp, frame(tree.parents[i]), frame(tree.links[i]), rels[k, i])
                    for i in moving
                ]
                writer.write(
                    conns["/tf"],
                    stamp,
                    ts.serialize_cdr(T["tf2_msgs/msg/TFMessage"](transforms=tfs), TOPICS["/tf"]),
                )
                js = T["sensor_msgs/msg/JointState"](
                    header=m.header(stamp, ""),
                    name=names,
                    position=j,
                    velocity=np.zeros(0),
                    effort=np.zeros(0),
                )
                writer.write(
                    conns["/joint_states"], stamp, ts.serialize_cdr(js, TOPICS["/joint_states"])
                )
    except Exception as exc:  # rosbags raises its own WriterError and OSError kinds
        if isinstance(exc, ExportError):
            raise
        raise ExportError(f"cannot write the ROS 2 bag {out}: {exc}") from exc
    return out
