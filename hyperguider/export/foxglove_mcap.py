"""The plan as an MCAP file for Foxglove (written with `foxglove-sdk`, Foxglove's own
schemas, protobuf-encoded): the scene, obstacles and footholds as SceneUpdate, the robot's link
meshes frame-locked to their links, FrameTransforms for the trunk and every link per state (the
3D panel plays the robot walking), both paths as PosesInFrame, the positional weights as a
coloured PointCloud, joint angles as JointStates and the learning metrics per iteration as JSON
a Plot panel charts. Channels: docs/formats.md; a layout: docs/foxglove.md."""

from __future__ import annotations

import dataclasses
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
    path_yaws,
    quat_xyzw,
    require,
    start_time_ns,
    time_axis,
    yaw_quat_xyzw,
)

CHANNELS = {
    "/scene": "foxglove.SceneUpdate",
    "/obstacles": "foxglove.SceneUpdate",
    "/footholds": "foxglove.SceneUpdate",
    "/robot": "foxglove.SceneUpdate",
    "/weights": "foxglove.PointCloud",
    "/global_path": "foxglove.PosesInFrame",
    "/local_path": "foxglove.PosesInFrame",
    "/tf": "foxglove.FrameTransforms",
    "/joint_states": "foxglove.JointStates",
    "/hyperguider/iterations": "hyperguider.Iteration",
}
"""Every channel (topic) the file holds and its schema name."""

ITERATION_SCHEMA = {
    "title": "hyperguider.Iteration",
    "description": "One learning iteration: a row of the paper's Table I.",
    "type": "object",
    "properties": {
        "index": {"type": "integer", "description": "1-based iteration number"},
        "time_s": {"type": "number", "description": "computation time"},
        "path_states": {"type": "integer", "description": "local states (path length)"},
        "requests": {"type": "integer", "description": "global plans requested"},
        "position_weights": {"type": "integer", "description": "learned positional weights"},
        "action_weights": {"type": "integer", "description": "learned action weights"},
        "reached_goal": {"type": "boolean"},
        "path_length_m": {"type": "number", "description": "trunk path length"},
        "partial_reason": {"type": "string"},
    },
}

LEG_COLORS = ((0.9, 0.3, 0.2), (0.2, 0.6, 0.9), (0.95, 0.75, 0.2), (0.4, 0.8, 0.4))
"""Foothold colours per leg, in the robot's leg order."""


def _ts(fm, ns: int):
    return fm.Timestamp(int(ns // 1_000_000_000), int(ns % 1_000_000_000))


def _pose(fm, xyz, xyzw):
    x, y, z = (float(v) for v in xyz)
    qx, qy, qz, qw = (float(v) for v in xyzw)
    return fm.Pose(
        position=fm.Vector3(x=x, y=y, z=z), orientation=fm.Quaternion(x=qx, y=qy, z=qz, w=qw)
    )


_IDENTITY = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))


def _scene_update(fm, plan: PlanExport, t0: int):
    stamp = _ts(fm, t0)
    tris = []
    for sm in plan.scene.meshes:
        terrain = plan.scene.terrains.get(sm.terrain)
        r, g, b = (c / 255 for c in terrain.color) if terrain else (0.7, 0.7, 0.7)
        v = np.asarray(sm.mesh.vertices, dtype=float)
        tris.append(
            fm.TriangleListPrimitive(
                pose=_pose(fm, *_IDENTITY),
                points=[fm.Point3(x=a, y=b_, z=c) for a, b_, c in v.tolist()],
                color=fm.Color(r=r, g=g, b=b, a=1.0),
                indices=np.asarray(sm.mesh.faces, dtype=np.int64).reshape(-1).tolist(),
            )
        )
    return fm.SceneUpdate(
        entities=[fm.SceneEntity(timestamp=stamp, frame_id=FRAME, id="scene", triangles=tris)]
    )


def _obstacles_update(fm, plan: PlanExport, t0: int):
    cubes = [
        fm.CubePrimitive(
            pose=_pose(fm, box.center, yaw_quat_xyzw(box.yaw)),
            size=fm.Vector3(x=box.size[0], y=box.size[1], z=box.size[2]),
            color=fm.Color(r=0.9, g=0.35, b=0.2, a=0.8),
        )
        for _, box in plan.obstacles
    ]
    return fm.SceneUpdate(
        entities=[
            fm.SceneEntity(
                timestamp=_ts(fm, t0),
                frame_id=FRAME,
                id="obstacles",
                cubes=cubes,
                metadata=[
                    fm.KeyValuePair(key="ids", value=",".join(str(k) for k, _ in plan.obstacles))
                ],
            )
        ]
    )


def _footholds_update(fm, plan: PlanExport, t0: int):
    d = 0.03
    spheres = [
        fm.SpherePrimitive(
            pose=_pose(fm, p, (0, 0, 0, 1)),
            size=fm.Vector3(x=d, y=d, z=d),
            color=fm.Color(r=LEG_COLORS[leg][0], g=LEG_COLORS[leg][1], b=LEG_COLORS[leg][2], a=1.0),
        )
        for leg, _, p in footholds(plan.states)
    ]
    return fm.SceneUpdate(
        entities=[
            fm.SceneEntity(timestamp=_ts(fm, t0), frame_id=FRAME, id="footholds", spheres=spheres)
        ]
    )


def _robot_update(fm, plan: PlanExport, links, t0: int):
    """One entity per link that has visual meshes, frame-locked to the link's frame."""
    import trimesh

    from ..robot.visuals import link_meshes

    entities = []
    for link, mesh in link_meshes(plan.robot.urdf_path).items():
        if link not in links:
            continue
        mesh = mesh.copy()
        # glTF carries vertex colours: textures and face colours become per-vertex colours.
        visual = mesh.visual.to_color() if mesh.visual.kind == "texture" else mesh.visual
        mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=visual.vertex_colors)
        entities.append(
            fm.SceneEntity(
                timestamp=_ts(fm, t0),
                frame_id=link,
                id=f"robot/{link}",
                frame_locked=True,
                models=[
                    fm.ModelPrimitive(
                        pose=_pose(fm, *_IDENTITY),
                        scale=fm.Vector3(x=1.0, y=1.0, z=1.0),
                        media_type="model/gltf-binary",
                        data=mesh.export(file_type="glb"),
                    )
                ],
            )
        )
    return fm.SceneUpdate(entities=entities)


def weight_cloud_data(points: np.ndarray, values: np.ndarray) -> tuple[bytes, int]:
    """Packed PointCloud bytes (x, y, z, weight float32; red, green, blue, alpha uint8) and
    the stride; colour runs blue (small) to red (the largest weight)."""
    n = len(values)
    rec = np.zeros(
        n,
        dtype=[
            ("x", "<f4"),
            ("y", "<f4"),
            ("z", "<f4"),
            ("weight", "<f4"),
            ("red", "u1"),
            ("green", "u1"),
            ("blue", "u1"),
            ("alpha", "u1"),
        ],
    )
    if n:
        p = np.asarray(points, dtype=float).reshape(n, 3)
        rec["x"], rec["y"], rec["z"] = p[:, 0], p[:, 1], p[:, 2]
        rec["weight"] = values
        s = np.asarray(values, dtype=float) / max(float(np.max(values)), 1e-12)
        rec["red"] = np.round(40 + 215 * s)
        rec["green"] = np.round(60 + 60 * (1 - np.abs(2 * s - 1)))
        rec["blue"] = np.round(255 - 215 * s)
        rec["alpha"] = 255
    return rec.tobytes(), rec.dtype.itemsize


def _weights_cloud(fm, plan: PlanExport, t0: int):
    data, stride = weight_cloud_data(plan.weight_points, plan.weight_values)
    F, U = fm.PackedElementFieldNumericType.Float32, fm.PackedElementFieldNumericType.Uint8
    fields = [
        fm.PackedElementField(name=n, offset=o, type=t)
        for n, o, t in (
            ("x", 0, F),
            ("y", 4, F),
            ("z", 8, F),
            ("weight", 12, F),
            ("red", 16, U),
            ("green", 17, U),
            ("blue", 18, U),
            ("alpha", 19, U),
        )
    ]
    return fm.PointCloud(
        timestamp=_ts(fm, t0),
        frame_id=FRAME,
        pose=_pose(fm, *_IDENTITY),
        point_stride=stride,
        fields=fields,
        data=data,
    )


def _poses(fm, t0: int, points, quats):
    return fm.PosesInFrame(
        timestamp=_ts(fm, t0),
        frame_id=FRAME,
        poses=[_pose(fm, p, q) for p, q in zip(points, quats, strict=True)],
    )


def _transform(fm, stamp, parent: str, child: str, T: np.ndarray):
    x, y, z, w = quat_xyzw(T[:3, :3])
    return fm.FrameTransform(
        timestamp=stamp,
        parent_frame_id=parent,
        child_frame_id=child,
        translation=fm.Vector3(x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3])),
        rotation=fm.Quaternion(x=float(x), y=float(y), z=float(z), w=float(w)),
    )


def write_mcap(
    plan: PlanExport,
    path: str | os.PathLike[str],
    *,
    speed: float = DEFAULT_SPEED,
    start_ns: int | None = None,
) -> Path:
    """Write the plan as a Foxglove MCAP file at `path` (overwrites)."""
    foxglove = require("foxglove", "MCAP")
    fm = require("foxglove.messages", "MCAP")
    fc = require("foxglove.channels", "MCAP")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    times = time_axis(plan.robot, plan.states, speed)
    t0 = start_time_ns(start_ns)
    stamps = [t0 + int(round(t * 1e9)) for t in times]
    tree = link_tree(plan.robot)
    roots, rels = link_transforms(plan.robot, tree, plan.states)
    positions = np.array([s.position for s in plan.states], dtype=float)
    quats = [quat_xyzw(s.rotation) for s in plan.states]
    gp = plan.global_path.reshape(-1, 3)
    g_quats = [yaw_quat_xyzw(y) for y in path_yaws(gp, plan.start.yaw)]
    names = plan.joint_names

    ctx = foxglove.Context()  # its own context: nothing else logged in this process leaks in
    try:
        writer = foxglove.open_mcap(out, allow_overwrite=True, context=ctx)
    except Exception as exc:  # the SDK raises its own FoxgloveError on I/O problems
        raise ExportError(f"cannot write the MCAP file {out}: {exc}") from exc
    with writer:
        ch = {
            topic: (
                foxglove.Channel(topic, schema=ITERATION_SCHEMA, context=ctx)
                if schema == "hyperguider.Iteration"
                else getattr(fc, schema.split(".")[1] + "Channel")(topic, context=ctx)
            )
            for topic, schema in CHANNELS.items()
        }
        ch["/scene"].log(_scene_update(fm, plan, t0), log_time=t0)
        ch["/obstacles"].log(_obstacles_update(fm, plan, t0), log_time=t0)
        ch["/footholds"].log(_footholds_update(fm, plan, t0), log_time=t0)
        ch["/robot"].log(_robot_update(fm, plan, set(tree.links) | {tree.root}, t0), log_time=t0)
        ch["/weights"].log(_weights_cloud(fm, plan, t0), log_time=t0)
        ch["/global_path"].log(_poses(fm, t0, gp, g_quats), log_time=t0)
        ch["/local_path"].log(_poses(fm, t0, positions, quats), log_time=t0)
        for k, it in enumerate(plan.iterations):
            ch["/hyperguider/iterations"].log(dataclasses.asdict(it), log_time=t0 + k * 1_000_000)
        for stamp_ns, s, root, rel in zip(stamps, plan.states, roots, rels, strict=True):
            stamp = _ts(fm, stamp_ns)
            tfs = [_transform(fm, stamp, FRAME, tree.root, root)]
            tfs += [
                _transform(fm, stamp, p, c, T)
                for p, c, T in zip(tree.parents, tree.links, rel, strict=True)
            ]
            ch["/tf"].log(fm.FrameTransforms(transforms=tfs), log_time=stamp_ns)
            j = np.asarray(s.joints, dtype=float).reshape(12)
            ch["/joint_states"].log(
                fm.JointStates(
                    timestamp=stamp,
                    joints=[
                        fm.JointState(name=n, position=float(v))
                        for n, v in zip(names, j, strict=True)
                    ],
                ),
                log_time=stamp_ns,
            )
    return out
