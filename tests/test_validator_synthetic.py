"""A path built by hand passes the independent validator: go1 walks one cycle of a
quasi-static crawl on flat ground (before each swing the trunk shifts, all four feet down,
until the centre of mass is over the centroid of the next support triangle). Without the body
shift the same crawl tips over whenever it lifts a hind leg. None of it comes from the planner."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
from path_validator import RULES, _robot, main, validate_path
from validator_ik import foot_ik, state_dict

from hyperguider.robot import package_share_dir, urdf_path

LEGS = ("FL", "FR", "RL", "RR")
NAMES = tuple((f"{leg}_hip_joint", f"{leg}_thigh_joint", f"{leg}_calf_joint") for leg in LEGS)
SCENE = """[scene]
name = "flat"
[scene.ground]
min = [-1.0, -1.0]
max = [1.5, 1.0]
[scene.start]
position = [0.0, 0.0, 0.3]
[scene.goal]
position = [0.5, 0.0, 0.3]
"""


@pytest.fixture(scope="module")
def go1():
    return _robot(str(urdf_path("go1")), (str(package_share_dir()),), NAMES)


def _sole(robot, leg: int) -> float:
    """Radius of the leg's foot sphere (go1's contact element)."""
    objs = robot.geom.geometryObjects
    shapes = [objs[i].geometry for i, _, element, _, _ in robot.shapes if element == leg]
    return next(s.radius for s in shapes if isinstance(s, coal.Sphere))


def crawl(robot, shift: bool = True, stride: float = 0.08, lift: float = 0.05) -> dict:
    """One crawl cycle (RL, FL, RR, FR) as a `hyperguider-path` document."""
    q = pin.neutral(robot.model)
    q[robot.idx_q] = [0.0, 0.9, -1.8]
    feet, _ = robot.place(q)
    q[2] = _sole(robot, 0) + 0.001 - feet[:, 2].min()  # soles 1 mm above the ground
    feet, _ = robot.place(q)

    def stand(q, swing=-1, swing_foot=None):
        for leg in range(4):
            q = foot_ik(robot, q, leg, swing_foot if leg == swing else feet[leg])
        return q

    states = [state_dict(robot, q, -1)]
    for leg in (2, 0, 3, 1):
        others = [k for k in range(4) if k != leg]
        if shift:  # the COM to the centroid of the next support triangle, in 5 states
            _, com = robot.place(q)
            move = feet[others, :2].mean(axis=0) - com[:2]
            for _ in range(5):
                q[:2] += move / 5
                q = stand(q)
                states.append(state_dict(robot, q, -1))
        start = feet[leg].copy()
        for t in (0.25, 0.5, 0.75):
            p = start + [stride * t, 0.0, lift * np.sin(np.pi * t)]
            q = stand(q, leg, p)
            states.append(state_dict(robot, q, leg))
        feet[leg] = start + [stride, 0.0, 0.0]
        q = stand(q)
        states.append(state_dict(robot, q, -1))
    return {
        "format": "hyperguider-path",
        "version": 1,
        "scene": "flat",
        "robot": "go1",
        "legs": list(LEGS),
        "joint_names": [list(n) for n in NAMES],
        "states": states,
        "obstacles": [],
    }


def test_hand_built_crawl_passes_every_rule(go1, tmp_path):
    (tmp_path / "flat.toml").write_text(SCENE)
    doc = crawl(go1)
    report = validate_path(doc, scene=tmp_path / "flat.toml", rules=RULES)
    assert report.failures == [], [str(f) for f in report.failures]
    assert len(report.states) == 1 + 4 * (5 + 3 + 1)
    swings = [k for k, s in enumerate(doc["states"]) if s["swing"] >= 0]
    assert [report.states[k].supporting for k in swings] == [3] * len(swings)
    assert all(s.supporting == 4 for k, s in enumerate(report.states) if k not in swings)
    assert report.worst_com_margin >= 0.03 and report.largest_slip < 1e-6
    assert 0 < report.largest_joint_jump < 0.6


def test_the_crawl_without_its_body_shift_tips_when_it_lifts_a_hind_leg(go1, tmp_path, capsys):
    (tmp_path / "flat.toml").write_text(SCENE)
    doc = crawl(go1, shift=False)
    report = validate_path(doc, scene=tmp_path / "flat.toml")
    # From the square stance the COM lies on the diagonal the lifted hind leg leaves open.
    hind = [k for k, s in enumerate(doc["states"]) if s["swing"] in (2, 3)]
    assert report.failing("balance") == hind == [1, 2, 3, 9, 10, 11]
    assert {f.rule for f in report.failures} == {"balance"}
    # The command line prints the same, one line per failure, and exits 1.
    import json

    (tmp_path / "p.json").write_text(json.dumps(doc))
    assert main([str(tmp_path / "p.json"), "--scene", str(tmp_path / "flat.toml")]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines == [str(f) for f in report.failures] + [report.summary()]
    assert all(line.startswith("state ") and ": balance: COM " in line for line in lines[:-1])
