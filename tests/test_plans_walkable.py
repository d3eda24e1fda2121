"""Plans a real robot could walk: every built-in robot up stairs10, go1 through a doorway, and
a real-mesh floor of double-sided and downward-facing triangles. Each plan is exported as a
`hyperguider-path` document and replayed by the independent validator (tests/path_validator.py:
its own kinematics and its own copy of the scene), which must find no failure of the rules the
planner is held to today (`ENFORCED_RULES`; the validator measures all of `RULES`)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from path_validator import ENFORCED_RULES, RULES, validate_path

from hyperguider import LocalPlannerParams, Session
from hyperguider.robot import list_robots


def _validate(session, tmp_path):
    """The session's plan exported, read back and checked against every rule."""
    out = session.export(tmp_path / "path.json")
    return validate_path(json.loads(out.read_text()), scene=session.scene.path, rules=RULES)


def _assert_walkable(session, result, tmp_path):
    its = result.iterations
    assert result.converged and its[-1].reached_goal, (
        [it.requests for it in its],
        its[-1].partial_reason,
    )
    report = _validate(session, tmp_path)
    broken = report.only(ENFORCED_RULES)
    assert not broken, [str(f) for f in broken[:10]] + [report.summary()]
    assert report.min_support >= 3
    return report


@pytest.mark.slow
@pytest.mark.parametrize("robot", [name for name, _ in list_robots()])
def test_every_builtin_robot_climbs_stairs10_soundly(robot, tmp_path):
    with Session("stairs10", robot, autoplan=False) as s:
        _assert_walkable(s, s.learn(10), tmp_path)


def test_go1_passes_a_045_m_doorway(tmp_path):
    with Session("doorway", autoplan=False) as s:
        result = s.learn(10)
        _assert_walkable(s, result, tmp_path)
        # It went through the doorway (y in [0.375, 0.825] at x = 0), not round the wall.
        trunk = np.array([st.position for st in s.snapshot().result.states])
        at_wall = trunk[np.argmin(np.abs(trunk[:, 0]))]
        assert 0.375 < at_wall[1] < 0.825


def _sketchup_floor(path):
    """A floor of coincident triangle pairs with opposite normals, a 0.1 m step up to a
    platform modelled as single downward-facing triangles, and a double-sided riser."""

    def quad(x0, x1, y0, y1, z):
        v = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], dtype=float)
        return v, np.array([[0, 1, 2], [0, 2, 3]])

    floor_v, floor_f = quad(-1.5, 1.5, -1.2, 1.2, 0.0)
    plat_v, plat_f = quad(1.5, 3.0, -1.2, 1.2, 0.1)
    riser_v = np.array([[1.5, -1.2, 0], [1.5, 1.2, 0], [1.5, 1.2, 0.1], [1.5, -1.2, 0.1]])
    parts = [
        (floor_v, np.vstack([floor_f, floor_f[:, ::-1]])),
        (plat_v, plat_f[:, ::-1]),  # faces down only
        (riser_v, np.vstack([floor_f, floor_f[:, ::-1]])),
    ]
    verts, faces, off = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.append(f + off)
        off += len(v)
    mesh = trimesh.Trimesh(np.vstack(verts), np.vstack(faces), process=False)
    assert (mesh.face_normals[:, 2] < -0.99).sum() == 4  # two down on the floor, two on top
    mesh.export(path)


@pytest.mark.parametrize("ground", [False, True], ids=["mesh-only", "ground-coincides"])
def test_mesh_with_double_sided_floor_triangles_plans_and_converges(tmp_path, ground):
    _sketchup_floor(tmp_path / "floor.obj")
    slab = "[scene.ground]\nmin = [-1.5, -1.2]\nmax = [3.0, 1.2]\n" if ground else ""
    (tmp_path / "s.toml").write_text(
        f"""[scene]
voxel_size = 0.05
{slab}[scene.start]
position = [-0.8, 0.0, 0.28]
[scene.goal]
position = [2.4, 0.0, 0.38]
[[mesh]]
file = "floor.obj"
fill = false
"""
    )
    with Session(str(tmp_path / "s.toml"), autoplan=False) as s:
        result = s.learn(10)
        report = _assert_walkable(s, result, tmp_path)
        # The feet stood on the platform's downward-facing triangles at the end.
        assert np.allclose(
            s.snapshot().result.states[-1].feet[:, 2], 0.1 + s.robot.sole_offset, atol=1e-6
        )
        # ... and the validator, from its own kinematics and its own copy of that floor, agrees.
        assert report.states[-1].supporting == 4
        assert np.allclose(report.states[-1].feet, s.snapshot().result.states[-1].feet, atol=1e-6)


def test_exported_path_document_passes_the_validator(tmp_path, capsys):
    """`hyperguider plan --path` writes the states; the validator replays the file itself
    (legs in the document's order, joints by the document's joint names), with the operator's
    box as a solid box in its own copy of the scene, as a library call and on the command line."""
    from path_validator import main as validator_main

    from hyperguider.cli import main

    out = tmp_path / "path.json"
    rc = main(["plan", "--scene", "stairs10", "--obstacle=-0.5,0.3,0.15,0.3,0.3,0.3",
               "--path", str(out)])  # fmt: skip
    assert rc in (0, None)
    doc = json.loads(out.read_text())
    assert doc["format"] == "hyperguider-path" and doc["legs"] == ["FL", "FR", "RL", "RR"]
    assert len(doc["obstacles"]) == 1
    report = validate_path(doc)
    assert len(report.states) == len(doc["states"]) > 100
    assert not report.only(ENFORCED_RULES) and report.min_support >= 3
    # Its feet are its own: pinocchio's forward kinematics meet the planner's foot points.
    feet = np.array([s["feet"] for s in doc["states"]])
    standing = np.array([st.standing for st in report.states])
    own = np.array([st.feet for st in report.states])
    assert np.abs(own - feet)[standing].max() < 1e-6
    capsys.readouterr()
    rc = validator_main([str(out)])
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1] == report.summary()
    assert lines[:-1] == [str(f) for f in report.failures]
    assert rc == (1 if report.failures else 0)


@pytest.mark.parametrize(
    "robot",
    [
        "go1",
        pytest.param("go2", marks=pytest.mark.slow),
        pytest.param("a1", marks=pytest.mark.slow),
    ],
)
def test_go1_crawls_stairs10_passing_every_rule(tmp_path, robot):
    """The quasi-static crawl (`gait="crawl"`, converges for go1, go2 and a1; docs/robots.md):
    converged, and the independent validator finds no failure of any of its rules, balance
    and joint jumps included (the default gait fails `balance` in about half its states).
    go2 needs the stride rule: its hind knees ran out of range without it."""
    crawl = LocalPlannerParams(gait="crawl", time_budget_s=None)
    with Session("stairs10", robot, autoplan=False, params=crawl) as s:
        report = _assert_walkable(s, s.learn(3), tmp_path)
        assert not report.failures, [str(f) for f in report.failures[:10]] + [report.summary()]
        assert report.worst_com_margin >= 0.02 - 1e-6
