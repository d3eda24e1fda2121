"""Foxglove messages for a plan (Foxglove's own schemas, from `foxglove-sdk`), shared by the
MCAP file and the live WebSocket view so both show the same channels: the scene, obstacles and
footholds as SceneUpdate, the robot's link meshes frame-locked to their links, FrameTransforms
for the trunk and every link per state, both paths as PosesInFrame, the positional weights as a
coloured PointCloud, joint angles as JointStates and the learning metrics as JSON.

Foxglove's 3D panel loads every glTF model as Y-up and turns it +90° about X into its Z-up
world (`gltf.scene.rotateX(Math.PI / 2)` in foxglove/studio's
packages/studio-base/src/panels/ThreeDeeRender/ModelCache.ts), so the link meshes, Z-up in the
URDF, are written turned -90° about X: glTF's own convention, drawn upright after that turn."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..planning.reasons import StopReason
from ..view.footholds import footholds
from ._links import link_transforms, link_tree
from ._plan import (
    FRAME,
    PlanExport,
    path_yaws,
    prefixed_frame,
    prefixed_topic,
    quat_xyzw,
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
        "partial_reason": {"type": "string", "description": "why the goal was not reached"},
        "stop_reason": {"type": "string", "enum": [r.value for r in StopReason]},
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


def scene_update(fm, scene, t0: int):
    """The scene's meshes, one triangle list each in its terrain's colour."""
    stamp = _ts(fm, t0)
    tris = []
    for sm in scene.meshes:
        terrain = scene.terrains.get(sm.terrain)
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


def obstacles_update(fm, obstacles, t0: int):
    """The virtual boxes ((id, BoxObstacle) pairs) as one entity of cubes."""
    cubes = [
        fm.CubePrimitive(
            pose=_pose(fm, box.center, yaw_quat_xyzw(box.yaw)),
            size=fm.Vector3(x=box.size[0], y=box.size[1], z=box.size[2]),
            color=fm.Color(r=0.9, g=0.35, b=0.2, a=0.8),
        )
        for _, box in obstacles
    ]
    return fm.SceneUpdate(
        entities=[
            fm.SceneEntity(
                timestamp=_ts(fm, t0),
                frame_id=FRAME,
                id="obstacles",
                cubes=cubes,
                metadata=[fm.KeyValuePair(key="ids", value=",".join(str(k) for k, _ in obstacles))],
            )
        ]
    )


def footholds_update(fm, states, t0: int):
    d = 0.03
    spheres = [
        fm.SpherePrimitive(
            pose=_pose(fm, p, (0, 0, 0, 1)),
            size=fm.Vector3(x=d, y=d, z=d),
            color=fm.Color(r=LEG_COLORS[leg][0], g=LEG_COLORS[leg][1], b=LEG_COLORS[leg][2], a=1.0),
        )
        for leg, _, p in footholds(states)
    ]
    return fm.SceneUpdate(
        entities=[
            fm.SceneEntity(timestamp=_ts(fm, t0), frame_id=FRAME, id="footholds", spheres=spheres)
        ]
    )


ZUP_TO_GLTF = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
"""-90° about X: a Z-up link mesh into glTF's Y-up frame (Foxglove turns it back +90°)."""


def link_glb(mesh) -> bytes:
    """A link's Z-up visual mesh as a Y-up GLB with per-vertex colours (glTF carries vertex
    colours: textures and face colours become per-vertex colours)."""
    import trimesh

    mesh = mesh.copy()
    visual = mesh.visual.to_color() if mesh.visual.kind == "texture" else mesh.visual
    mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=visual.vertex_colors)
    mesh.apply_transform(ZUP_TO_GLTF)
    return mesh.export(file_type="glb")


def robot_link_glbs(robot, links) -> dict[str, bytes]:
    """GLB of every link in `links` that has visual meshes (loaded once per URDF)."""
    from ..robot.visuals import link_meshes

    return {
        link: link_glb(mesh) for link, mesh in link_meshes(robot.urdf_path).items() if link in links
    }


def robot_update(fm, glbs: dict[str, bytes], t0: int, prefix: str = ""):
    """One entity per link that has visual meshes, frame-locked to the link's frame."""
    entities = []
    for link, glb in glbs.items():
        entities.append(
            fm.SceneEntity(
                timestamp=_ts(fm, t0),
                frame_id=prefixed_frame(prefix, link),
                id=f"robot/{link}",
                frame_locked=True,
                models=[
                    fm.ModelPrimitive(
                        pose=_pose(fm, *_IDENTITY),
                        scale=fm.Vector3(x=1.0, y=1.0, z=1.0),
                        media_type="model/gltf-binary",
                        data=glb,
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


def weights_cloud(fm, points, values, t0: int):
    data, stride = weight_cloud_data(points, values)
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


def poses_in_frame(fm, t0: int, points, quats):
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


def frame_transforms(fm, stamp_ns: int, tree, root: np.ndarray, rel: np.ndarray, prefix=""):
    """One state's FrameTransforms: map → trunk (`root`), and every link relative to its
    parent (`rel`, as `_links.link_transforms` gives them)."""
    stamp = _ts(fm, stamp_ns)
    tfs = [_transform(fm, stamp, FRAME, prefixed_frame(prefix, tree.root), root)]
    tfs += [
        _transform(fm, stamp, prefixed_frame(prefix, p), prefixed_frame(prefix, c), T)
        for p, c, T in zip(tree.parents, tree.links, rel, strict=True)
    ]
    return fm.FrameTransforms(transforms=tfs)


def walk_transforms(fm, plan: PlanExport, stamps, prefix: str = "") -> list:
    """One FrameTransforms per state, stamped `stamps`."""
    tree = link_tree(plan.robot)
    roots, rels = link_transforms(plan.robot, tree, plan.states)
    return [
        frame_transforms(fm, t, tree, root, rel, prefix)
        for t, root, rel in zip(stamps, roots, rels, strict=True)
    ]


def joint_state(fm, names, stamp_ns: int, state):
    """One state's 12 joint angles."""
    joints = np.asarray(state.joints, dtype=float).reshape(12)
    return fm.JointStates(
        timestamp=_ts(fm, stamp_ns),
        joints=[
            fm.JointState(name=n, position=float(v)) for n, v in zip(names, joints, strict=True)
        ],
    )


def joint_states(fm, plan: PlanExport, stamps) -> list:
    names = plan.joint_names
    return [joint_state(fm, names, t, s) for t, s in zip(stamps, plan.states, strict=True)]


def plan_layer_messages(fm, plan: PlanExport, t0: int, glbs: dict[str, bytes], prefix: str = ""):
    """{channel: message} of everything that holds one message per plan (logged at `t0`)."""
    positions = np.array([s.position for s in plan.states], dtype=float)
    quats = [quat_xyzw(s.rotation) for s in plan.states]
    gp = plan.global_path.reshape(-1, 3)
    g_quats = [yaw_quat_xyzw(y) for y in path_yaws(gp, plan.start.yaw)]
    return {
        "/scene": scene_update(fm, plan.scene, t0),
        "/obstacles": obstacles_update(fm, plan.obstacles, t0),
        "/footholds": footholds_update(fm, plan.states, t0),
        "/robot": robot_update(fm, glbs, t0, prefix),
        "/weights": weights_cloud(fm, plan.weight_points, plan.weight_values, t0),
        "/global_path": poses_in_frame(fm, t0, gp, g_quats),
        "/local_path": poses_in_frame(fm, t0, positions, quats),
    }


def iteration_rows(plan: PlanExport) -> list[dict]:
    """The learning run's rows as the JSON the /hyperguider/iterations channel carries."""
    return [dataclasses.asdict(it) for it in plan.iterations]


def make_channels(foxglove, ctx, prefix: str = "") -> dict:
    """{channel name (unprefixed): SDK channel} for every channel of CHANNELS, in `ctx`."""
    fc = foxglove.channels
    return {
        topic: (
            foxglove.Channel(prefixed_topic(prefix, topic), schema=ITERATION_SCHEMA, context=ctx)
            if schema == "hyperguider.Iteration"
            else getattr(fc, schema.split(".")[1] + "Channel")(
                prefixed_topic(prefix, topic), context=ctx
            )
        )
        for topic, schema in CHANNELS.items()
    }
