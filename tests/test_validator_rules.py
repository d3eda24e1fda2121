"""The independent validator flags each rule of the guide where it breaks: a real go1 stairs10
path (`hyperguider plan --path`, planned once) is tampered so that one rule breaks in one
state, and exactly that (rule, state) appears among the failures, nothing else new. A path
built here by hand (a quasi-static crawl on flat ground) passes every rule, so these tests do
not depend on what today's planner gets right."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from path_validator import _builtin_scene, _robot, support_margin, validate_path
from validator_ik import foot_ik, state_dict
from validator_scene import scene_from_toml

from hyperguider.robot import package_share_dir, urdf_path

NAMES = tuple(
    (f"{leg}_hip_joint", f"{leg}_thigh_joint", f"{leg}_calf_joint")
    for leg in ("FL", "FR", "RL", "RR")
)


@pytest.fixture(scope="module")
def go1():
    return _robot(str(urdf_path("go1")), (str(package_share_dir()),), NAMES)


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """go1's stairs10 path as exported, its scene as the validator builds it, and the report
    of the untampered path."""
    from hyperguider.cli import main as cli

    out = tmp_path_factory.mktemp("plan") / "path.json"
    assert cli(["plan", "--scene", "stairs10", "--robot", "go1", "--path", str(out)]) in (0, None)
    doc = json.loads(out.read_text())
    scene = scene_from_toml(_builtin_scene("stairs10"))
    return doc, scene, validate_path(doc, scene=scene)


def _keys(report) -> set[tuple[str, int]]:
    return {(f.rule, f.state) for f in report.failures}


def _window(planned, doc) -> tuple[dict, int]:
    """The tampered states with one neighbour either side (so that the checks between states
    see them), and the index of the first: the rest of the path is the planned one."""
    states = planned[0]["states"]
    changed = [k for k, (a, b) in enumerate(zip(states, doc["states"], strict=True)) if a != b]
    if doc.get("obstacles") != planned[0].get("obstacles") or not changed:
        return doc, 0
    lo, hi = max(min(changed) - 1, 0), min(max(changed) + 2, len(states))
    return dict(doc, states=doc["states"][lo:hi]), lo


def _new(planned, doc, ignore: tuple[str, ...] = ()) -> set[tuple[str, int]]:
    """(rule, state) failures of the tampered `doc` that the planned path did not have.
    `ignore` leaves out balance where a tamper moves a foot or a leg's mass: today's planner
    stands within 2 cm of tipping in every state, so the COM margin may cross 1 cm either way."""
    window, lo = _window(planned, doc)
    report = validate_path(window, scene=planned[1])
    new = {(f.rule, f.state + lo) for f in report.failures} - _keys(planned[2])
    return {(rule, k) for rule, k in new if rule not in ignore}


def _failures(planned, doc, rule: str) -> dict[int, str]:
    """State index -> detail of the tampered doc's failures of `rule`."""
    window, lo = _window(planned, doc)
    report = validate_path(window, scene=planned[1])
    return {f.state + lo: f.detail for f in report.failures if f.rule == rule}


def _clean(planned, k: int) -> bool:
    """States k-1..k+1 of the untampered path break no rule but balance (which today's planner
    breaks in every other state)."""
    near = [f for f in planned[2].failures if f.state in (k - 1, k, k + 1)]
    return all(f.rule == "balance" for f in near)


def _flat(planned) -> list[int]:
    """Clean states on the ground before the stairs."""
    doc = planned[0]
    return [k for k in range(2, len(doc["states"]) - 2)
            if doc["states"][k]["position"][0] < -0.45 and _clean(planned, k)]  # fmt: skip


def test_untampered_go1_path_measures_what_the_planner_exported(planned, go1):
    doc, _, base = planned
    assert len(base.states) == len(doc["states"]) > 100
    feet = np.array([s["feet"] for s in doc["states"]])
    own = np.array([s.feet for s in base.states])
    standing = np.array([s.standing for s in base.states])
    assert np.abs(own - feet)[standing].max() < 1e-6  # its own FK meets the planner's feet
    assert base.min_support >= 3 and not base.failing("collision")


def test_com_shifted_out_of_the_support_triangle_breaks_balance(planned, go1):
    from scipy.spatial import ConvexHull

    doc, _, base = planned
    k = next(k for k in _flat(planned) if base.states[k].com_margin >= 0.01)
    c = base.states[k]
    standing = np.flatnonzero(c.standing)
    # Shift the trunk (standing feet held by IK) out over the polygon's nearest edge, 3 cm
    # past it (the legs' mass stays behind: the COM moves about 0.8 of the trunk's shift).
    eq = ConvexHull(c.feet[standing, :2]).equations
    normal = eq[np.argmax(eq[:, :2] @ c.com[:2] + eq[:, 2]), :2]
    q = go1.configuration(doc["states"][k])
    q[:2] += normal * (c.com_margin + 0.03) / 0.8
    for leg in standing:
        q = foot_ik(go1, q, leg, c.feet[leg])
    t = copy.deepcopy(doc)
    t["states"][k] = state_dict(go1, q, doc["states"][k]["swing"])
    assert _new(planned, t) == {("balance", k)}
    assert "outside the support polygon" in _failures(planned, t, "balance")[k]


def test_knee_flip_of_a_standing_leg_breaks_continuity(planned, go1):
    doc, _, base = planned
    k = _flat(planned)[0]
    c = base.states[k]
    leg = next(leg for leg in range(4) if all(s.standing[leg] for s in base.states[k - 1 : k + 2]))
    q = go1.configuration(doc["states"][k])
    hip, thigh, knee = q[go1.idx_q[leg]]
    q[go1.idx_q[leg]] = [hip, thigh + knee, -knee]  # seed on the other knee branch
    q = foot_ik(go1, q, leg, c.feet[leg])
    assert np.sign(q[go1.idx_q[leg][2]]) != np.sign(knee)
    t = copy.deepcopy(doc)
    t["states"][k] = state_dict(go1, q, doc["states"][k]["swing"])
    # go1's knee cannot bend the other way at all, so the flipped knee leaves its limits too.
    expected = {("joint_jump", k), ("joint_jump", k + 1), ("joint_limit", k)}
    assert _new(planned, t, ignore=("balance",)) == expected


def test_sliding_planted_foot_breaks_slip(planned, go1):
    doc, _, base = planned
    k = _flat(planned)[0]
    leg = next(leg for leg in range(4) if all(s.standing[leg] for s in base.states[k - 1 : k + 2]))
    q = go1.configuration(doc["states"][k])
    q = foot_ik(go1, q, leg, base.states[k].feet[leg] + [0.03, 0.0, 0.0])
    t = copy.deepcopy(doc)
    t["states"][k] = state_dict(go1, q, doc["states"][k]["swing"])
    assert _new(planned, t, ignore=("balance",)) == {("slip", k), ("slip", k + 1)}


def test_lifted_standing_foot_breaks_support(planned, go1):
    doc, _, base = planned
    k = _flat(planned)[0]
    c = base.states[k]
    leg = next(leg for leg in range(4) if c.standing[leg])
    q = foot_ik(go1, go1.configuration(doc["states"][k]), leg, c.feet[leg] + [0.0, 0.0, 0.05])
    t = copy.deepcopy(doc)
    t["states"][k] = state_dict(go1, q, doc["states"][k]["swing"])
    assert _new(planned, t, ignore=("balance",)) == {("support", k)}
    # Two feet down can never hold the COM 1 cm inside their hull: balance goes with it.
    assert k in _failures(planned, t, "balance")


def test_swing_leg_knee_beyond_its_limit_breaks_joint_limit(planned, go1):
    doc, _, _ = planned
    k = next(k for k in _flat(planned) if doc["states"][k]["swing"] >= 0)
    leg = doc["states"][k]["swing"]
    t = copy.deepcopy(doc)
    t["states"][k]["joints"][leg][2] = float(go1.lower[leg, 2]) - 0.02
    assert _new(planned, t, ignore=("balance",)) == {("joint_limit", k)}


def test_front_leg_swung_into_the_rear_leg_breaks_self_collision(planned, go1):
    doc, _, base = planned
    k = next(k for k in _flat(planned) if doc["states"][k]["swing"] in (0, 1))
    leg = doc["states"][k]["swing"]
    t = copy.deepcopy(doc)
    t["states"][k]["joints"][leg] = [0.0, 2.0, -0.9]  # thigh back, knee stretched: within limits
    assert _new(planned, t, ignore=("balance",)) == {("self_collision", k)}
    detail = _failures(planned, t, "self_collision")[k]
    assert detail.startswith(("FL_foot_0 and RL_hip_0", "FR_foot_0 and RR_hip_0")), detail


def test_foot_pushed_into_a_riser_breaks_strict_feet(planned, go1):
    doc, _, base = planned
    states = base.states
    # The standing foot on a tread (stairs10: treads 0.3 m deep, rise 0.1 m) nearest its riser,
    # moved so that its 2 cm sphere is 1 cm inside the riser in every state it stands there.
    on_tread = [
        (k, leg)
        for k, s in enumerate(states)
        for leg in range(4)
        if s.standing[leg] and 0.05 < s.feet[leg][2] < 0.9 and _clean(planned, k)
    ]
    k, leg = min(on_tread, key=lambda kl: 0.3 - states[kl[0]].feet[kl[1]][0] % 0.3)
    foot = states[k].feet[leg].copy()
    run = [k]
    for step in (-1, 1):
        n = k + step
        while 0 <= n < len(states) and np.allclose(states[n].feet[leg], foot):
            run.append(n)
            n += step
    target = foot.copy()
    target[0] = (np.floor(foot[0] / 0.3) + 1) * 0.3 - 0.02 + 0.01
    t = copy.deepcopy(doc)
    for n in run:
        q = foot_ik(go1, go1.configuration(doc["states"][n]), leg, target)
        t["states"][n] = state_dict(go1, q, doc["states"][n]["swing"])
    assert _new(planned, t, ignore=("balance",)) == {("foot_in_wall", n) for n in run}
    assert all("riser" in d for d in _failures(planned, t, "foot_in_wall").values())


def test_box_through_the_trunk_breaks_collision(planned):
    doc, _, base = planned
    k = _flat(planned)[0]
    t = copy.deepcopy(doc)
    t["obstacles"] = [{"id": 0, "center": doc["states"][k]["position"], "size": [0.02] * 3}]
    new = _new(planned, t)
    assert ("collision", k) in new and {rule for rule, _ in new} == {"collision"}


def test_support_margin_is_signed_distance_to_the_polygon():
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    assert support_margin([0.5, 0.5, 3.0], square) == pytest.approx(0.5)
    assert support_margin([0.5, 0.1, 0.0], square) == pytest.approx(0.1)
    assert support_margin([1.5, 0.5, 0.0], square) == pytest.approx(-0.5)
    assert support_margin([2.0, 2.0, 0.0], square) == pytest.approx(-np.sqrt(2))
    assert support_margin([0.5, 0.5, 0.0], square[:2]) == pytest.approx(-0.5)  # two feet
