"""The exports as the viewers draw them: the MCAP's glTF link meshes decoded and turned the way
Foxglove's 3D panel turns every glTF model (+90° about X, ModelCache.ts), posed by the file's
own /tf, must land on the robot's link meshes posed by the plan; a ROS 2 bag's /tf + /tf_static
must put every link where the plan does (what RViz draws with no robot_state_publisher); a
frame prefix renames the robot's frames and topics but not /tf nor `map`."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
import yaml
from _plan_files import matrix as _matrix
from _plan_files import read_bag, read_mcap
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from hyperguider import Session
from hyperguider.errors import ExportError
from hyperguider.export import FRAME, export_plan, plan_export

START_NS = 1_700_000_000_000_000_000
FOXGLOVE_GLTF_TURN = Rotation.from_euler("x", 90, degrees=True).as_matrix()
"""What Foxglove applies to a loaded glTF scene: `gltf.scene.rotateX(Math.PI / 2)`."""


@pytest.fixture(scope="module")
def plan():
    with Session("stairs10", autoplan=False) as s:
        s.iterate()
        yield plan_export(s)


def _glb_vertices(data: bytes) -> np.ndarray:
    """Every mesh vertex of a GLB in the glTF scene's frame (node matrices applied), decoded
    from the bytes by the glTF 2.0 layout, not by the library that wrote them."""
    magic, version, _ = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2
    n, kind = struct.unpack_from("<I4s", data, 12)
    assert kind == b"JSON"
    doc = json.loads(data[20 : 20 + n])
    m, kind = struct.unpack_from("<I4s", data, 20 + n)
    assert kind == b"BIN\x00"
    blob = data[28 + n : 28 + n + m]

    def accessor(i):
        a = doc["accessors"][i]
        assert a["componentType"] == 5126 and a["type"] == "VEC3"  # float32 xyz
        view = doc["bufferViews"][a["bufferView"]]
        start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
        return np.frombuffer(blob, "<f4", a["count"] * 3, start).reshape(-1, 3).astype(float)

    def local(node):
        T = np.eye(4)
        if "matrix" in node:
            return np.array(node["matrix"], dtype=float).reshape(4, 4).T  # column-major
        if "scale" in node:
            T = T @ np.diag([*node["scale"], 1.0])
        if "rotation" in node:
            R = np.eye(4)
            R[:3, :3] = Rotation.from_quat(node["rotation"]).as_matrix()
            T = R @ T
        if "translation" in node:
            T[:3, 3] += node["translation"]
        return T

    out = []

    def walk(i, parent):
        node = doc["nodes"][i]
        T = parent @ local(node)
        if "mesh" in node:
            for prim in doc["meshes"][node["mesh"]]["primitives"]:
                v = accessor(prim["attributes"]["POSITION"])
                out.append(v @ T[:3, :3].T + T[:3, 3])
        for c in node.get("children", ()):
            walk(c, T)

    for root in doc["scenes"][doc.get("scene", 0)]["nodes"]:
        walk(root, np.eye(4))
    return np.concatenate(out)


def _world(local: dict, parent: dict, frame: str) -> np.ndarray:
    if parent[frame] == FRAME:
        return local[frame]
    return _world(local, parent, parent[frame]) @ local[frame]


def _fk_links(plan, k: int) -> dict[str, np.ndarray]:
    """Every link's world pose at state k, straight from pinocchio (not from any export)."""
    import pinocchio as pin

    robot, s = plan.robot, plan.states[k]
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = s.rotation, s.position
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.configuration(T, np.ravel(s.joints)))
    return {f.name: data.oMf[i].homogeneous for i, f in enumerate(robot.model.frames)}


def test_foxglove_draws_the_glb_link_meshes_upright_on_the_plan(plan, tmp_path):
    from hyperguider.robot.visuals import link_meshes

    _, _, msgs = read_mcap(export_plan(plan, tmp_path / "p.mcap", start_ns=START_NS))
    ((_, robot),) = msgs["/robot"]
    meshes = link_meshes(plan.robot.urdf_path)
    decoded = {e.frame_id: _glb_vertices(e.models[0].data) for e in robot.entities}
    assert set(decoded) == set(meshes) and len(decoded) >= 5

    # In the file the thigh hangs along glTF's -Y (down in a Y-up model), not along -Z.
    thigh = decoded["FL_thigh"]
    assert thigh[:, 1].min() < -0.2 and thigh[:, 2].min() > -0.1

    S = len(plan.states)
    for k in (0, S // 2, S - 1):
        tfs = msgs["/tf"][k][1].transforms
        parent = {t.child_frame_id: t.parent_frame_id for t in tfs}
        local = {t.child_frame_id: _matrix(t.translation, t.rotation) for t in tfs}
        fk = _fk_links(plan, k)
        for link, v in decoded.items():
            T = _world(local, parent, link)
            drawn = (v @ FOXGLOVE_GLTF_TURN.T) @ T[:3, :3].T + T[:3, 3]
            ref = np.asarray(meshes[link].vertices) @ fk[link][:3, :3].T + fk[link][:3, 3]
            gap = max(cKDTree(ref).query(drawn)[0].max(), cKDTree(drawn).query(ref)[0].max())
            assert gap < 1e-3, (link, k, gap)
        for i, leg in enumerate(plan.robot.legs):
            foot = plan.robot.model.frames[leg.foot_frame].name
            T = _world(local, parent, foot)
            drawn = (decoded[foot] @ FOXGLOVE_GLTF_TURN.T) @ T[:3, :3].T + T[:3, 3]
            centre = (drawn.min(axis=0) + drawn.max(axis=0)) / 2
            assert np.linalg.norm(centre - plan.states[k].feet[i]) < 5e-3, (foot, k)


@pytest.mark.parametrize("prefix", ["", "plan/"])
def test_bag_tf_and_tf_static_pose_every_link_for_rviz(plan, tmp_path, prefix):
    out = export_plan(plan, tmp_path / "bag", start_ns=START_NS, frame_prefix=prefix)
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 8
    qos = {
        t["topic_metadata"]["name"]: t["topic_metadata"] for t in meta["topics_with_message_count"]
    }
    # v8 keeps the QoS as a YAML string (what Humble and Iron parse); latched = transient local
    static_qos = qos["/tf_static"]["offered_qos_profiles"]
    assert isinstance(static_qos, str) and yaml.safe_load(static_qos)[0]["durability"] == 1
    assert yaml.safe_load(qos["/tf"]["offered_qos_profiles"])[0]["durability"] == 2
    p = prefix.rstrip("/")
    named = (lambda t: f"/{p}{t}") if p else (lambda t: t)
    assert set(qos) == {
        "/tf",
        "/tf_static",
        *(named(t) for t in ("/robot_description", "/global_path", "/local_path")),
        *(named(t) for t in ("/joint_trajectory", "/footholds", "/obstacles", "/joint_states")),
    }

    _, _, msgs = read_bag(out)
    ((_, static),) = msgs["/tf_static"]
    S = len(plan.states)
    assert len(msgs["/tf"]) == S
    fixed = {t.child_frame_id for t in static.transforms}
    robot_frames = {t.child_frame_id for t in msgs["/tf"][0][1].transforms} | fixed
    assert all(f.startswith(prefix) for f in robot_frames)
    assert f"{prefix}FL_foot" in fixed and f"{prefix}FL_thigh" not in fixed
    for k in (0, S // 2, S - 1):
        tfs = list(msgs["/tf"][k][1].transforms) + list(static.transforms)
        parent = {t.header.frame_id: None for t in tfs} | {
            t.child_frame_id: t.header.frame_id for t in tfs
        }
        assert len(parent) - 1 == len(tfs)  # one tree: map plus one entry per child, no repeat
        local = {
            t.child_frame_id: _matrix(t.transform.translation, t.transform.rotation) for t in tfs
        }
        fk = _fk_links(plan, k)
        for frame in local:
            np.testing.assert_allclose(
                _world(local, parent, frame), fk[frame[len(prefix) :]], atol=1e-6
            )
        for i, leg in enumerate(plan.robot.legs):
            foot = prefix + plan.robot.model.frames[leg.foot_frame].name
            gap = np.linalg.norm(_world(local, parent, foot)[:3, 3] - plan.states[k].feet[i])
            assert gap < 5e-3


def test_mcap_frame_prefix_renames_robot_frames_and_topics(plan, tmp_path):
    _, _, msgs = read_mcap(
        export_plan(plan, tmp_path / "p.mcap", start_ns=START_NS, frame_prefix="plan")
    )
    assert "/tf" in msgs and "/plan/robot" in msgs and "/plan/local_path" in msgs
    assert "/robot" not in msgs
    tfs = msgs["/tf"][0][1].transforms
    assert {t.parent_frame_id for t in tfs if not t.parent_frame_id.startswith("plan/")} == {FRAME}
    assert all(t.child_frame_id.startswith("plan/") for t in tfs)
    ((_, robot),) = msgs["/plan/robot"]
    assert all(e.frame_id.startswith("plan/") for e in robot.entities)
    ((_, path),) = msgs["/plan/local_path"]
    assert path.frame_id == FRAME


def test_a_bad_frame_prefix_is_a_one_line_error(plan, tmp_path):
    for bad in ("1plan/", "plan//x", "pl an", "/plan"):
        with pytest.raises(ExportError, match="not a ROS name") as err:
            export_plan(plan, tmp_path / "x.mcap", frame_prefix=bad)
        assert "\n" not in str(err.value)
    with pytest.raises(ExportError, match="JSON"):
        export_plan(plan, tmp_path / "x.json", frame_prefix="plan/")


def test_the_layout_is_in_the_apps_import_format_with_every_3d_channel_shown():
    """The shape foxglove/studio's layout browser exports and imports (LayoutData): panel ids
    `Type!id` in `configById`, the split tree in `layout` naming only those ids."""
    from hyperguider.export._foxglove_msgs import CHANNELS
    from hyperguider.export.foxglove_layout import foxglove_layout

    for prefix in ("", "plan/"):
        layout = foxglove_layout(prefix)
        assert set(layout) == {
            "configById",
            "globalVariables",
            "userNodes",
            "linkedGlobalVariables",
            "playbackConfig",
            "layout",
        }
        assert "version" not in layout and "content" not in layout  # not the SDK's format

        def ids(node):
            if isinstance(node, str):
                return [node]
            assert node["direction"] in ("row", "column")
            return ids(node["first"]) + ids(node["second"])

        panels = ids(layout["layout"])
        assert sorted(panels) == sorted(layout["configById"])
        assert {p.split("!")[0] for p in panels} == {"3D", "Plot"}
        (three_d,) = [c for p, c in layout["configById"].items() if p.startswith("3D!")]
        drawn = {
            t
            for t, s in CHANNELS.items()
            if s.split(".")[1] in ("SceneUpdate", "PointCloud", "PosesInFrame")
        }
        named = {("/" + prefix + t[1:]) if prefix else t for t in drawn}
        assert set(three_d["topics"]) == named
        assert all(three_d["topics"][t]["visible"] is True for t in named)
        plots = json.dumps([c for p, c in layout["configById"].items() if p.startswith("Plot!")])
        assert f"/{prefix}hyperguider/iterations.requests" in plots


def test_the_shipped_rviz_config_subscribes_the_bags_latched_topics_transient_local():
    from pathlib import Path

    from hyperguider.export.rosbag import LATCHED

    doc = yaml.safe_load(
        (Path(__file__).resolve().parents[1] / "docs" / "hyperguider.rviz").read_text()
    )
    manager = doc["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == FRAME
    topics = {}
    for d in manager["Displays"]:
        sub = d.get("Topic") or d.get("Description Topic")
        if sub:
            topics[sub["Value"]] = sub["Durability Policy"]
    assert set(topics) == set(LATCHED) - {"/joint_trajectory", "/tf_static"}
    assert set(topics.values()) == {"Transient Local"}
