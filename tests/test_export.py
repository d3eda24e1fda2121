"""Plans out of the tool: the hyperguider-path JSON, ROS 2 bags and Foxglove MCAP, written
for a learned stairs10 plan and read back with the libraries a user would read them with
(our JSON reader, rosbags' reader, mcap's reader with the protobuf decoder)."""

from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np
import pytest
from _plan_files import matrix as _matrix
from _plan_files import read_bag as _read_bag
from _plan_files import read_mcap as _read_mcap

from hyperguider import Session
from hyperguider.cli import main
from hyperguider.errors import ExportError
from hyperguider.export import (
    FRAME,
    export_plan,
    guess_format,
    plan_export,
    read_path_document,
    time_axis,
)
from hyperguider.export._plan import require
from hyperguider.view import footholds

SPEED = 0.05
"""Not the default, and slow enough that the trunk's speed bound sets most states' durations
(not the gait's phases), so a writer that ignores `speed` fails the timing checks."""
START_NS = 1_700_000_000_000_000_000
BOX = ((-0.4, 0.7, 0.3), (0.2, 0.2, 0.2), 0.3)
"""A box beside the start, off the path: the exports must carry it."""


@pytest.fixture(scope="module")
def session():
    with Session("stairs10", autoplan=False) as s:
        s.add_obstacle(*BOX)
        result = s.learn(10)
        assert result.iterations[-1].reached_goal
        yield s


@pytest.fixture(scope="module")
def plan(session):
    return plan_export(session)


# ---------------------------------------------------------------------- hyperguider-path JSON
def test_path_json_round_trips_the_plans_states(session, plan, tmp_path):
    out = session.export(tmp_path / "plan.json", speed=SPEED)
    doc = read_path_document(out)
    states = session.snapshot().result.states
    assert len(doc.states) == len(states) > 10
    for a, b in zip(doc.states, states, strict=True):
        np.testing.assert_allclose(a.position, b.position, atol=1e-12)
        np.testing.assert_allclose(a.rotation, b.rotation, atol=1e-9)
        np.testing.assert_allclose(a.joints, np.asarray(b.joints).reshape(4, 3), atol=1e-12)
        np.testing.assert_allclose(a.feet, np.asarray(b.feet).reshape(4, 3), atol=1e-12)
        assert list(a.on_surface) == list(b.on_surface) and a.swing == b.swing
        if b.touchdown is None:
            assert a.touchdown is None
        else:
            np.testing.assert_allclose(a.touchdown, b.touchdown, atol=1e-12)
            assert a.touchdown_on == b.touchdown_on
    assert any(s.touchdown is not None for s in states)
    robot = session.robot
    assert doc.header["format"] == "hyperguider-path" and doc.header["version"] == 1
    assert doc.header["legs"] == [leg.name for leg in robot.legs]
    assert doc.header["joint_names"] == [list(leg.joint_names) for leg in robot.legs]
    np.testing.assert_allclose(doc.times, time_axis(session.robot, states, SPEED))
    law = doc.header["time_law"]
    assert law["max_speed"] == SPEED and law["swing_s"] == pytest.approx(
        2 * (robot.standing_height / 9.81) ** 0.5
    )
    np.testing.assert_allclose(doc.states[0].position, session.state.start.position)
    np.testing.assert_allclose(doc.states[-1].position, session.state.goal.position)
    assert [o["center"] for o in doc.header["obstacles"]] == [list(BOX[0])]
    raw = json.loads(out.read_text())
    assert len(raw["global_path"]) == len(session.snapshot().result.global_plan.cells)


def test_path_json_reader_refuses_other_documents(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(ExportError, match="not a hyperguider-path"):
        read_path_document(bad)
    bad.write_text(json.dumps({"format": "hyperguider-path", "version": 99, "states": []}))
    with pytest.raises(ExportError, match="version 99"):
        read_path_document(bad)


# ---------------------------------------------------------------------------------- ROS 2 bag
@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_rosbag_holds_the_plan(plan, tmp_path, storage):
    out = export_plan(plan, tmp_path / "plan", speed=SPEED, storage=storage, start_ns=START_NS)
    assert (out / "metadata.yaml").is_file()
    assert any(p.suffix == (".db3" if storage == "sqlite3" else ".mcap") for p in out.iterdir())
    counts, types, msgs = _read_bag(out)
    S = len(plan.states)
    assert counts["/tf"] == counts["/joint_states"] == S
    for topic in (
        "/robot_description",
        "/global_path",
        "/local_path",
        "/joint_trajectory",
        "/footholds",
        "/obstacles",
    ):
        assert counts[topic] == 1, topic
    assert types["/global_path"] == types["/local_path"] == "nav_msgs/msg/Path"
    assert types["/joint_trajectory"] == "trajectory_msgs/msg/JointTrajectory"

    names = [n for leg in plan.robot.legs for n in leg.joint_names]
    ((_, traj),) = msgs["/joint_trajectory"]
    assert list(traj.joint_names) == names and len(traj.points) == S
    np.testing.assert_allclose(traj.points[7].positions, np.ravel(plan.states[7].joints))
    assert all(m.name == names for _, m in msgs["/joint_states"])

    ((_, local),) = msgs["/local_path"]
    ((_, glob),) = msgs["/global_path"]
    assert local.header.frame_id == glob.header.frame_id == FRAME
    assert len(local.poses) == S and len(glob.poses) == len(plan.global_path)
    first, last = local.poses[0].pose.position, local.poses[-1].pose.position
    np.testing.assert_allclose([first.x, first.y, first.z], plan.start.position, atol=1e-9)
    np.testing.assert_allclose([last.x, last.y, last.z], plan.goal.position, atol=1e-9)
    g0, g1 = glob.poses[0].pose.position, glob.poses[-1].pose.position
    half = plan.voxel_size * np.sqrt(3) / 2 + 1e-9
    assert np.linalg.norm(np.subtract([g0.x, g0.y, g0.z], plan.start.position)) <= half
    assert np.linalg.norm(np.subtract([g1.x, g1.y, g1.z], plan.goal.position)) <= half

    tf = [m.transforms[0] for _, m in msgs["/tf"]]
    assert {(t.header.frame_id, t.child_frame_id) for t in tf} == {(FRAME, plan.trunk_frame)}
    for t, s in ((tf[0], plan.states[0]), (tf[-1], plan.states[-1])):
        np.testing.assert_allclose(
            _matrix(t.transform.translation, t.transform.rotation)[:3, :3], s.rotation, atol=1e-9
        )
        tr = t.transform.translation
        np.testing.assert_allclose([tr.x, tr.y, tr.z], s.position, atol=1e-9)

    ((_, obstacles),) = msgs["/obstacles"]
    boxes = [m for m in obstacles.markers if m.ns == "virtual_boxes"]
    assert len(boxes) == 1 and boxes[0].type == 1
    np.testing.assert_allclose([boxes[0].scale.x, boxes[0].scale.y, boxes[0].scale.z], BOX[1])
    ((_, feet),) = msgs["/footholds"]
    assert len(feet.poses) == len(footholds(plan.states)) >= 4
    ((_, urdf),) = msgs["/robot_description"]
    assert urdf.data == plan.robot.urdf_path.read_text()


def test_rosbag_time_axis_follows_the_time_law(plan, tmp_path):
    out = export_plan(plan, tmp_path / "timed.bag", speed=SPEED, start_ns=START_NS)
    _, _, msgs = _read_bag(out)
    log_times = np.array([t for t, _ in msgs["/tf"]])
    stamps = np.array(
        [
            m.transforms[0].header.stamp.sec * 10**9 + m.transforms[0].header.stamp.nanosec
            for _, m in msgs["/tf"]
        ]
    )
    assert np.array_equal(log_times, stamps) and stamps[0] == START_NS
    assert np.all(np.diff(stamps) > 0)
    p = np.array([s.position for s in plan.states])
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    law = time_axis(plan.robot, plan.states, SPEED)
    np.testing.assert_allclose(np.diff(stamps) * 1e-9, np.diff(law), atol=2e-9)
    assert np.all(np.diff(stamps) * 1e-9 * SPEED >= step - 2e-9)  # never above the speed
    at_speed = np.isclose(np.diff(stamps) * 1e-9 * SPEED, step, atol=2e-9) & (step > 0)
    assert at_speed.mean() > 0.5  # at 0.05 m/s the speed bound sets most states' durations
    ((_, traj),) = msgs["/joint_trajectory"]
    last = traj.points[-1].time_from_start
    total = last.sec + last.nanosec * 1e-9
    assert total == pytest.approx((stamps[-1] - stamps[0]) * 1e-9, abs=1e-8)
    assert total >= step.sum() / SPEED - 1e-9


def test_rosbag_refuses_to_overwrite(plan, tmp_path):
    (tmp_path / "taken").mkdir()
    with pytest.raises(ExportError, match="already exists"):
        export_plan(plan, tmp_path / "taken")


# ------------------------------------------------------------------------------ Foxglove MCAP
def test_mcap_plays_the_robot_walking_in_foxglove(session, plan, tmp_path):
    from hyperguider.export._links import link_tree

    out = session.export(tmp_path / "plan.mcap", speed=SPEED, start_ns=START_NS)
    schemas, counts, msgs = _read_mcap(out)
    S = len(plan.states)
    assert schemas["/scene"] == schemas["/obstacles"] == schemas["/robot"] == "foxglove.SceneUpdate"
    assert schemas["/weights"] == "foxglove.PointCloud"
    assert schemas["/global_path"] == schemas["/local_path"] == "foxglove.PosesInFrame"
    assert schemas["/tf"] == "foxglove.FrameTransforms"
    assert counts["/tf"] == counts["/joint_states"] == S
    history = session.snapshot().history
    assert counts["/hyperguider/iterations"] == len(history) >= 1

    # Every link is in the tree every state, and the tree puts each foot where the plan does.
    tree = link_tree(plan.robot)
    tf_times = [t for t, _ in msgs["/tf"]]
    assert tf_times[0] == START_NS and np.all(np.diff(tf_times) > 0)
    for k in (0, S // 2, S - 1):
        tfs = msgs["/tf"][k][1].transforms
        parent = {t.child_frame_id: t.parent_frame_id for t in tfs}
        assert parent[tree.root] == FRAME and set(parent) == {tree.root, *tree.links}
        local = {t.child_frame_id: _matrix(t.translation, t.rotation) for t in tfs}

        def world(frame, local=local, parent=parent):
            return local[frame] if parent[frame] == FRAME else world(parent[frame]) @ local[frame]

        for i, leg in enumerate(plan.robot.legs):
            foot = plan.robot.model.frames[leg.foot_frame].name
            np.testing.assert_allclose(world(foot)[:3, 3], plan.states[k].feet[i], atol=5e-3)

    ((_, local_path),) = msgs["/local_path"]
    assert local_path.frame_id == FRAME and len(local_path.poses) == S
    p0, p1 = local_path.poses[0].position, local_path.poses[-1].position
    np.testing.assert_allclose([p0.x, p0.y, p0.z], plan.start.position, atol=1e-9)
    np.testing.assert_allclose([p1.x, p1.y, p1.z], plan.goal.position, atol=1e-9)
    ((_, global_path),) = msgs["/global_path"]
    assert len(global_path.poses) == len(plan.global_path)

    ((_, cloud),) = msgs["/weights"]
    assert len(cloud.data) // cloud.point_stride == len(plan.weight_values)
    assert cloud.frame_id == FRAME
    ((_, robot),) = msgs["/robot"]
    assert len(robot.entities) >= 5
    assert all(e.frame_locked and e.frame_id in parent for e in robot.entities)
    assert all(e.models[0].data[:4] == b"glTF" for e in robot.entities)
    ((_, obstacles),) = msgs["/obstacles"]
    assert len(obstacles.entities[0].cubes) == 1

    rows = [m for _, m in msgs["/hyperguider/iterations"]]
    assert [r["requests"] for r in rows] == [it.requests for it in history]
    assert [r["index"] for r in rows] == [it.index for it in history]


def test_mcap_weights_are_a_coloured_point_cloud(plan, tmp_path):
    # stairs10 may converge without learning a weight: give the plan some to draw.
    pts = np.array([[0.1, 0.2, 0.3], [1.0, 0.0, 0.5], [2.0, -0.1, 0.9]])
    vals = np.array([0.5, 2.0, 4.0])
    weighted = dataclasses.replace(plan, weight_points=pts, weight_values=vals)
    _, _, msgs = _read_mcap(export_plan(weighted, tmp_path / "w.mcap", start_ns=START_NS))
    ((_, cloud),) = msgs["/weights"]
    offsets = {f.name: f.offset for f in cloud.fields}
    assert set(offsets) == {"x", "y", "z", "weight", "red", "green", "blue", "alpha"}
    raw = np.frombuffer(cloud.data, np.uint8).reshape(-1, cloud.point_stride)

    def field(name, dtype):
        o = offsets[name]
        return raw[:, o : o + np.dtype(dtype).itemsize].copy().view(dtype).ravel()

    xyz = np.column_stack([field(n, "<f4") for n in "xyz"])
    np.testing.assert_allclose(xyz, pts, atol=1e-6)
    np.testing.assert_allclose(field("weight", "<f4"), vals, rtol=1e-6)
    red, blue = field("red", "u1"), field("blue", "u1")
    assert red[2] > red[0] and blue[2] < blue[0]  # the largest weight is the reddest


# -------------------------------------------------------------------------- choosing formats
def test_format_follows_the_extension():
    assert guess_format("a/run.json") == "json"
    assert guess_format("run.MCAP") == "mcap"
    assert guess_format("runs/plan") == guess_format("plan.bag") == "rosbag2"
    with pytest.raises(ExportError, match="cannot tell"):
        guess_format("plan.txt")


def test_bad_speed_and_missing_extra_are_one_line_errors(plan, tmp_path, monkeypatch):
    with pytest.raises(ExportError, match="speed"):
        export_plan(plan, tmp_path / "x.json", speed=0.0)
    monkeypatch.setitem(sys.modules, "rosbags.rosbag2", None)  # as if rosbags were absent
    with pytest.raises(ExportError) as err:
        require("rosbags.rosbag2", "ROS 2 bag")
    assert "hyperguider[export]" in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ExportError, match="hyperguider\\[export\\]"):
        export_plan(plan, tmp_path / "bag")


def test_cli_writes_path_json_and_mcap(tmp_path, capsys):
    path_file, mcap_file = tmp_path / "path.json", tmp_path / "plan.mcap"
    code = main(
        [
            "plan",
            "--scene",
            "stairs10",
            "--max-iterations",
            "2",
            "--path",
            str(path_file),
            "--export",
            str(mcap_file),
            "--speed",
            "0.4",
        ]
    )
    assert code in (0, 1)
    out = capsys.readouterr().out
    assert f"wrote {path_file}" in out and f"wrote {mcap_file}" in out
    doc = read_path_document(path_file)
    assert doc.header["speed"] == 0.4 and len(doc.states) > 10
    assert doc.header["joint_names"][0][0] == "FL_hip_joint"
    _, counts, _ = _read_mcap(mcap_file)
    assert counts["/tf"] == len(doc.states)


def test_cli_writes_a_ros2_bag_folder_that_rosbags_reads(tmp_path, capsys):
    """`hyperguider plan --export DIR` (the README's ROS 2 bag line), on a small scene; the
    bag is read back with rosbags and matches the path JSON written beside it."""
    from _kill_harness import TINY_TOML

    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY_TOML)
    bag, path_file = tmp_path / "run_bag", tmp_path / "path.json"
    argv = ["plan", "--scene", str(scene), "--max-iterations", "1", "--speed", "0.4"]
    assert main([*argv, "--path", str(path_file), "--export", str(bag)]) == 0
    assert f"wrote {bag}" in capsys.readouterr().out
    assert (bag / "metadata.yaml").is_file() and any(p.suffix == ".db3" for p in bag.iterdir())
    doc = read_path_document(path_file)
    counts, types, msgs = _read_bag(bag)
    S = len(doc.states)
    assert S > 10 and counts["/tf"] == counts["/joint_states"] == S
    assert types["/local_path"] == "nav_msgs/msg/Path"
    ((_, traj),) = msgs["/joint_trajectory"]
    assert len(traj.points) == S
    # Timed at 0.4 m/s: the walk's last stamp is the path JSON's last time.
    last = traj.points[-1].time_from_start
    assert last.sec + last.nanosec * 1e-9 == pytest.approx(doc.times[-1] - doc.times[0], abs=1e-6)


def test_cli_refuses_a_bad_export_target_before_planning(tmp_path, capsys, monkeypatch):
    import hyperguider.session

    def no_session(*args, **kwargs):
        raise AssertionError("a Session was built (maps, a plan) before the target was checked")

    monkeypatch.setattr(hyperguider.session, "Session", no_session)
    (tmp_path / "taken").mkdir()
    for argv in (
        ["--export", str(tmp_path / "plan.txt")],
        ["--export", str(tmp_path / "taken")],
        ["--export", str(tmp_path / "p.mcap"), "--speed", "-1"],
    ):
        assert main(["plan", "--scene", "stairs10", *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("hyperguider: error:") and "\n" not in err


def test_the_documented_foxglove_layout_is_the_generated_one():
    from pathlib import Path

    from hyperguider.export.foxglove_layout import foxglove_layout

    doc = Path(__file__).resolve().parents[1] / "docs" / "foxglove-layout.json"
    layout = foxglove_layout()
    assert json.loads(doc.read_text()) == layout, "regenerate docs/foxglove-layout.json"
    text = json.dumps(layout)
    from hyperguider.export.foxglove_mcap import CHANNELS

    for topic in ("/scene", "/robot", "/weights", "/local_path", "/hyperguider/iterations"):
        assert topic in CHANNELS and f'"{topic}' in text


def test_exports_carry_the_whole_followed_global_path_not_the_last_piece(monkeypatch):
    """A box mid-staircase makes the local planner replan; the plan file, the XR frame and
    the session file's summary must all hold the global path from the start cell to the goal
    cell (the last plan alone starts where the robot backed up to)."""
    from hyperguider.planning import world as world_mod
    from hyperguider.session.fileformat import ResultSummary
    from hyperguider.xr import protocol
    from hyperguider.xr.payloads import result_frame

    # The replan needs a global path into the box: the heading-aware search (on by default
    # since issue 21) routes the body around it, and one piece is then the whole path.
    monkeypatch.setattr(world_mod, "HEADING_AWARE", False)
    with Session("stairs10", autoplan=False) as s:
        s.add_obstacle(center=(1.35, 0.0, 0.6), size=(0.2, 0.2, 0.2))
        s.iterate()
        result = s.snapshot().result
        followed = result.followed
        assert followed is not None and len(followed.pieces) >= 2
        assert len(followed.cells) > len(result.global_plan.cells)
        spec = s.world.spec
        whole = spec.index_to_world(followed.cells)
        assert tuple(followed.cells[0]) == tuple(s.world.snap(s.state.start, "start"))
        np.testing.assert_allclose(plan_export(s).global_path, whole)
        _, arrays = protocol.decode_binary(result_frame(s, result))
        np.testing.assert_allclose(arrays["global"], whole, atol=1e-5)
        np.testing.assert_array_equal(ResultSummary.of(result).global_cells, followed.cells)
