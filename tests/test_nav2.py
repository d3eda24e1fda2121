"""Nav2 waypoints both ways: the followed path out as a FollowWaypoints goal YAML (PoseStamped
in map), and such a YAML in as the route to plan (waypoints, then the goal); bad files are
one-line errors that name the file and the field and change nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from hyperguider import Session
from hyperguider.cli import main
from hyperguider.errors import ExportError
from hyperguider.export import FRAME, plan_export
from hyperguider.export.nav2 import read_nav2_waypoints, write_nav2_waypoints


@pytest.fixture(scope="module")
def planned():
    with Session("stairs10", autoplan=False) as s:
        s.iterate()
        yield s, plan_export(s)


def test_the_followed_path_goes_out_as_a_follow_waypoints_goal(planned, tmp_path):
    _, plan = planned
    out = write_nav2_waypoints(plan, tmp_path / "wp.yaml", spacing=0.4)
    doc = yaml.safe_load(out.read_text())
    assert list(doc) == ["poses"]  # the FollowWaypoints goal's one required field
    poses = doc["poses"]
    assert all(set(p) == {"header", "pose"} for p in poses)
    assert all(p["header"] == {"frame_id": FRAME, "stamp": {"sec": 0, "nanosec": 0}} for p in poses)
    xyz = np.array([[p["pose"]["position"][k] for k in "xyz"] for p in poses])
    np.testing.assert_allclose(xyz[-1], plan.goal.position, atol=1e-9)
    gaps = np.linalg.norm(np.diff(np.vstack([plan.start.position, xyz]), axis=0), axis=1)
    trunk = np.array([s.position for s in plan.states])
    length = np.linalg.norm(np.diff(trunk, axis=0), axis=1).sum()
    assert len(poses) >= int(length / 0.4) - 1 and np.all(gaps < 0.4 + 0.1)
    for p in xyz:  # every waypoint is a state of the plan
        assert np.min(np.linalg.norm(trunk - p, axis=1)) < 1e-9
    q = poses[len(poses) // 2]["pose"]["orientation"]
    assert q["x"] == q["y"] == 0.0 and math.isclose(q["z"] ** 2 + q["w"] ** 2, 1.0)

    back = read_nav2_waypoints(out)  # and our reader gives the same poses back
    np.testing.assert_allclose([b.position for b in back], xyz, atol=1e-12)
    yaws = [
        2 * math.atan2(p["pose"]["orientation"]["z"], p["pose"]["orientation"]["w"]) for p in poses
    ]
    np.testing.assert_allclose(np.unwrap([b.yaw for b in back]), np.unwrap(yaws), atol=1e-9)


def test_a_nav2_yaml_becomes_the_route(planned, tmp_path):
    s, plan = planned
    f = write_nav2_waypoints(plan, tmp_path / "wp.yaml", spacing=1.0)
    poses = read_nav2_waypoints(f)
    with Session("stairs10", autoplan=False) as fresh:
        version = fresh.state.version
        n = fresh.import_waypoints(f)
        assert n == len(poses) - 1 >= 1
        st = fresh.state
        assert st.version == version + 1  # one edit: one undo step
        np.testing.assert_allclose(
            [p.position for _, p in st.waypoints], [p.position for p in poses[:-1]]
        )
        np.testing.assert_allclose(st.goal.position, poses[-1].position)
        assert st.goal.yaw == pytest.approx(poses[-1].yaw)
        fresh.iterate()
        assert fresh.snapshot().result.stats.reached_goal
        assert fresh.undo() and fresh.state.waypoints == ()


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("poses: [", "not valid YAML"),
        ("poses: []", "non-empty list"),
        ("something: 1", "missing 'poses'"),
        ("poses:\n- pose: {position: {x: 1, y: 2}}", "poses[0].pose.position: missing 'z'"),
        ("poses:\n- pose: {position: {x: a, y: 2, z: 0}}", "poses[0].pose.position.x"),
        (
            "poses:\n- header: {frame_id: odom}\n  pose: {position: {x: 1, y: 2, z: 0}}",
            "poses[0].header.frame_id: 'odom'",
        ),
        (
            "poses:\n- pose: {position: {x: 1, y: 2, z: 0}, orientation: {x: 0, y: 0, z: 0, w: 0}}",
            "zero quaternion",
        ),
    ],
)
def test_bad_waypoint_files_are_one_line_errors(planned, tmp_path, text, field):
    s, _ = planned
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    before = s.state
    with pytest.raises(ExportError) as err:
        s.import_waypoints(bad)
    msg = str(err.value)
    assert str(bad) in msg and field in msg and "\n" not in msg
    assert s.state == before


def test_cli_writes_nav2_waypoints_and_plans_a_route_from_them(tmp_path, capsys):
    wp = tmp_path / "route.yaml"
    assert main(["plan", "--scene", "stairs10", "--max-iterations", "1", "--nav2", str(wp)]) == 0
    assert f"wrote {wp}" in capsys.readouterr().out
    n = len(read_nav2_waypoints(wp))
    out = tmp_path / "again.yaml"
    argv = ["plan", "--scene", "stairs10", "--max-iterations", "1", "--waypoints-yaml", str(wp)]
    assert main([*argv, "--nav2", str(out)]) == 0
    assert f"{n - 1} waypoints, then the goal" in capsys.readouterr().out
    np.testing.assert_allclose(
        read_nav2_waypoints(out)[-1].position, read_nav2_waypoints(wp)[-1].position
    )


def test_cli_refuses_a_bad_route_or_target_before_planning(tmp_path, capsys, monkeypatch):
    import hyperguider.session

    def no_session(*a, **k):
        raise AssertionError("a session was built for a command that should fail first")

    monkeypatch.setattr(hyperguider.session, "Session", no_session)
    bad = tmp_path / "bad.yaml"
    bad.write_text("poses: 3")
    for argv in (
        ["--waypoints-yaml", str(bad)],
        ["--waypoints-yaml", str(tmp_path / "missing.yaml")],
        ["--nav2", str(tmp_path / "wp.txt")],
        ["--nav2", str(tmp_path / "wp.yaml"), "--nav2-spacing", "0"],
        ["--frame-prefix", "plan/"],  # no --export to prefix
        ["--export", str(tmp_path / "p.mcap"), "--frame-prefix", "9lives"],
    ):
        assert main(["plan", "--scene", "stairs10", *argv]) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err.startswith("hyperguider: error:") and "\n" not in err, err
