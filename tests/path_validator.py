"""An independent check of exported paths: pinocchio and coal on their own copy of the robot
(built from the URDF, SRDF for the disabled self-collision pairs) and of the scene (built from
the scene's TOML, tests/validator_scene.py), sharing no code with the planner. Of the
`hyperguider-path` document it reads only the trunk poses, joint angles and swing legs: the
feet, the centre of mass and every contact come from its own kinematics.

Rules (each failure is reported as (rule, state index, detail)):

- `collision`: a collision shape other than a foot's contact element is more than 5 mm inside
  the scene (virtual boxes included).
- `foot_in_wall`: a foot's contact element is more than 5 mm inside the scene: pressed into a
  riser or a wall, or sunk into the floor (a foot may only touch the surface under it).
- `support`: fewer than three standing feet. A foot stands when its contact element is within
  1 cm of a near-horizontal scene face (within 30 degrees of level) and the document does not
  say that its leg swings.
- `balance`: the whole-body centre of mass (every link's mass), projected along gravity (-z),
  is less than 1 cm inside the convex hull of the standing feet (negative margin: outside).
- `slip`: a foot standing in two consecutive states moves more than 2 cm between them.
- `joint_jump`: a joint of a leg standing in two consecutive states changes by more than
  0.6 rad between them.
- `joint_limit`: a joint outside its URDF limits.
- `self_collision`: two shapes of different legs, or of a leg and the trunk, intersect (pairs
  the robot's SRDF disables, and shapes on adjacent links, are skipped).

A foot is the link frame on its leg's last joint farthest from that joint; its contact element
is the set of shapes on that joint lying wholly within 6 cm of the foot point.

    python tests/path_validator.py PATH.json [--scene SCENE.toml] [--urdf ROBOT.urdf]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
from validator_kinematics import ValidatorRobot  # noqa: E402
from validator_scene import (  # noqa: E402
    ValidatorScene,
    add_boxes,
    scene_from_toml,
    scene_from_triangles,
)

RULES = (
    "collision",
    "foot_in_wall",
    "support",
    "balance",
    "slip",
    "joint_jump",
    "joint_limit",
    "self_collision",
)
ENFORCED_RULES = ("collision", "support", "slip", "joint_limit", "self_collision")
"""The rules the planner's tests assert today (tests/test_plans_walkable.py, test_local_planner);
the others are measured and reported. Extend it as the planner learns them."""


@dataclass(frozen=True)
class Limits:
    max_penetration: float = 0.005
    max_foot_penetration: float = 0.005
    support_gap: float = 0.01
    com_margin: float = 0.01
    max_slip: float = 0.02
    max_joint_jump: float = 0.6
    limit_tolerance: float = 1e-6


@dataclass(frozen=True)
class Failure:
    rule: str
    state: int
    detail: str

    def __str__(self) -> str:
        return f"state {self.state}: {self.rule}: {self.detail}"


@dataclass
class StateCheck:
    """What the validator measured in one state (world frame, metres)."""

    index: int
    feet: np.ndarray
    com: np.ndarray
    standing: np.ndarray
    joints: np.ndarray
    penetration: float = 0.0
    worst_shape: str = ""
    foot_penetration: float = 0.0
    com_margin: float = np.inf
    self_collisions: int = 0
    """Intersecting leg-leg and leg-trunk pairs."""
    self_penetration: float = 0.0
    self_pair: tuple[str, str] = ("", "")
    foot_depths: np.ndarray = field(default_factory=lambda: np.zeros(4))
    """Per leg: how deep its contact element is inside the scene."""
    foot_normals: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))

    @property
    def supporting(self) -> int:
        return int(self.standing.sum())


@dataclass
class Report:
    states: list[StateCheck] = field(default_factory=list)
    failures: list[Failure] = field(default_factory=list)
    largest_slip: float = 0.0
    largest_joint_jump: float = 0.0

    def failing(self, rule: str) -> list[int]:
        """State indices that break `rule` (sorted, unique)."""
        return sorted({f.state for f in self.failures if f.rule == rule})

    def only(self, rules: Sequence[str]) -> list[Failure]:
        return [f for f in self.failures if f.rule in rules]

    @property
    def worst_com_margin(self) -> float:
        return min((s.com_margin for s in self.states), default=np.inf)

    @property
    def worst_penetration(self) -> float:
        return max((s.penetration for s in self.states), default=0.0)

    @property
    def worst_foot_penetration(self) -> float:
        return max((s.foot_penetration for s in self.states), default=0.0)

    @property
    def worst_self_penetration(self) -> float:
        return max((s.self_penetration for s in self.states), default=0.0)

    @property
    def min_support(self) -> int:
        return min((s.supporting for s in self.states), default=4)

    def summary(self) -> str:
        n = len(self.states)
        counts = ", ".join(f"{r} {len(self.failing(r))}" for r in RULES if self.failing(r))
        return (
            f"{n} states, {len(self.failures)} failures ({counts or 'none'}); worst COM margin "
            f"{self.worst_com_margin * 100:.1f} cm, largest slip {self.largest_slip * 100:.1f} cm, "
            f"largest joint jump {self.largest_joint_jump:.2f} rad, deepest non-foot shape "
            f"{self.worst_penetration * 1000:.1f} mm, deepest foot "
            f"{self.worst_foot_penetration * 1000:.1f} mm, fewest feet down {self.min_support}"
        )


def _depth(shape, tf: coal.Transform3s, scene: ValidatorScene, radius: float, center):
    """Deepest penetration of one placed shape into the scene, and that contact's normal."""
    worst, normal = 0.0, np.zeros(3)
    for s in scene.near(center, radius):
        req = coal.CollisionRequest()
        req.enable_contact = True
        req.num_max_contacts = 64
        res = coal.CollisionResult()
        if coal.collide(shape, tf, s.shape, s.transform, req, res):
            for c in res.getContacts():
                if abs(float(c.penetration_depth)) > worst:
                    worst, normal = abs(float(c.penetration_depth)), np.asarray(c.normal)
    return worst, normal


def support_margin(point: np.ndarray, feet: np.ndarray) -> float:
    """Signed distance (m) from `point` to the boundary of the convex hull of `feet` (xy):
    positive inside. Fewer than three feet make a degenerate polygon: minus the distance."""
    p, f = np.asarray(point, float)[:2], np.asarray(feet, float).reshape(-1, 3)[:, :2]
    if len(f) == 0:
        return -np.inf
    if len(f) < 3:
        a, b = f[0], f[-1]
        ab = b - a
        t = 0.0 if not ab.any() else np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
        return -float(np.linalg.norm(p - (a + t * ab)))
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(f)
    except QhullError:  # collinear feet
        return support_margin(point, np.column_stack([f[[0, -1]], np.zeros(2)]))
    # Each facet: n . x + d <= 0 inside, n unit outward.
    dist = hull.equations[:, :2] @ p + hull.equations[:, 2]
    if np.all(dist <= 0):
        return float(-dist.max())
    best = np.inf
    pts = f[hull.vertices]
    for a, b in zip(pts, np.roll(pts, -1, axis=0), strict=True):
        ab = b - a
        t = np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(p - (a + t * ab))))
    return -best


class PathValidator:
    """Replays states of one URDF robot in one validator scene."""

    def __init__(
        self,
        urdf: str,
        package_dirs: Sequence[str],
        vertices: np.ndarray | None = None,
        faces: np.ndarray | None = None,
        boxes: Sequence = (),
        *,
        scene: ValidatorScene | None = None,
        limits: Limits = Limits(),
    ) -> None:
        """`scene`, or a caller's triangle soup (`vertices`, `faces`) plus boxes given as
        (center, size, yaw) or {"center", "size", "yaw"}."""
        if scene is None:
            boxes = [
                b if isinstance(b, dict) else {"center": b[0], "size": b[1], "yaw": b[2]}
                for b in boxes
            ]
            scene = scene_from_triangles(vertices, faces, boxes)
        self.urdf, self.package_dirs = str(urdf), tuple(str(p) for p in package_dirs)
        self.scene = scene
        self.limits = limits

    def check(
        self,
        states: Sequence[dict],
        joint_names: Sequence[Sequence[str]],
        rules: Sequence[str] = ENFORCED_RULES,
        legs: Sequence[str] = ("FL", "FR", "RL", "RR"),
    ) -> Report:
        """Every state against `rules` (default: the enforced ones; `RULES` for all)."""
        unknown = set(rules) - set(RULES)
        if unknown:
            raise ValueError(f"unknown rules {sorted(unknown)}; known: {', '.join(RULES)}")
        report = Report()
        robot = _robot(self.urdf, self.package_dirs, tuple(tuple(n) for n in joint_names))
        robot.leg_names = list(legs)
        fail = report.failures.append
        for n, st in enumerate(states):
            c = self._state(robot, n, st)
            report.states.append(c)
            for rule, detail in self._state_failures(robot, c):
                if rule in rules:
                    fail(Failure(rule, n, detail))
        for n in range(1, len(report.states)):
            for rule, detail in self._step_failures(robot, report, n):
                if rule in rules:
                    fail(Failure(rule, n, detail))
        report.failures.sort(key=lambda f: (f.state, RULES.index(f.rule)))
        return report

    def _state(self, robot: ValidatorRobot, n: int, st: dict) -> StateCheck:
        lim, scene = self.limits, self.scene
        q = robot.configuration(st)
        feet, com = robot.place(q)
        swing = int(st.get("swing", -1))
        c = StateCheck(n, feet, com, np.zeros(4, bool), robot.leg_joints(q))
        for shape, tf, center, radius, name, leg in robot.placed_shapes():
            depth, normal = _depth(shape, tf, scene, radius, center)
            if leg < 0:
                if depth > c.penetration:
                    c.penetration, c.worst_shape = depth, name
                continue
            if depth > c.foot_depths[leg]:
                c.foot_depths[leg], c.foot_normals[leg] = depth, normal
            if leg != swing and not c.standing[leg]:
                req, res = coal.DistanceRequest(), coal.DistanceResult()
                gap = coal.distance(shape, tf, scene.floor_tree(), coal.Transform3s(), req, res)
                c.standing[leg] = gap <= lim.support_gap
        c.foot_penetration = float(c.foot_depths.max())
        c.com_margin = support_margin(com, feet[c.standing])
        c.self_collisions, c.self_penetration, c.self_pair = robot.self_collision()
        return c

    def _state_failures(self, robot: ValidatorRobot, c: StateCheck):
        lim = self.limits
        if c.penetration > lim.max_penetration:
            yield "collision", f"{c.worst_shape} {c.penetration * 1000:.1f} mm inside the scene"
        for leg in range(4):
            if c.foot_depths[leg] > lim.max_foot_penetration:
                up = abs(c.foot_normals[leg][2]) >= np.cos(np.radians(30))
                where = "sunk into the floor" if up else "pressed into a riser or wall"
                yield "foot_in_wall", (
                    f"{robot.leg_names[leg]} foot {where}, {c.foot_depths[leg] * 1000:.1f} mm"
                )
        if c.supporting < 3:
            yield "support", f"{c.supporting} feet down"
        if c.com_margin < lim.com_margin:
            where = "outside" if c.com_margin < 0 else "only inside"
            yield "balance", (
                f"COM {abs(c.com_margin) * 100:.1f} cm {where} the support polygon of "
                f"{c.supporting} feet (needs {lim.com_margin * 100:.1f} cm inside)"
            )
        for leg, k, value, lo, hi in robot.limit_violations(c.joints, lim.limit_tolerance):
            yield "joint_limit", (
                f"{robot.joint_names[leg][k]} = {value:.3f} rad outside [{lo:.3f}, {hi:.3f}]"
            )
        if c.self_collisions:
            (a, b), n = c.self_pair, c.self_collisions
            more = f" (and {n - 1} more pairs)" if n > 1 else ""
            yield "self_collision", (
                f"{a} and {b} intersect by {c.self_penetration * 1000:.1f} mm{more}"
            )

    def _step_failures(self, robot: ValidatorRobot, report: Report, n: int):
        lim, a, b = self.limits, report.states[n - 1], report.states[n]
        for leg in np.flatnonzero(a.standing & b.standing):
            slip = float(np.linalg.norm(b.feet[leg] - a.feet[leg]))
            report.largest_slip = max(report.largest_slip, slip)
            if slip > lim.max_slip:
                yield "slip", f"{robot.leg_names[leg]} foot slid {slip * 100:.1f} cm while planted"
            jumps = np.abs(b.joints[leg] - a.joints[leg])
            report.largest_joint_jump = max(report.largest_joint_jump, float(jumps.max()))
            k = int(np.argmax(jumps))
            if jumps[k] > lim.max_joint_jump:
                yield "joint_jump", (
                    f"{robot.joint_names[leg][k]} of standing leg {robot.leg_names[leg]} "
                    f"moved {jumps[k]:.2f} rad"
                )


@lru_cache(maxsize=16)
def _robot(urdf: str, package_dirs: tuple[str, ...], names: tuple) -> ValidatorRobot:
    return ValidatorRobot(urdf, package_dirs, names)


def _builtin_scene(name: str) -> Path:
    import importlib.resources

    try:
        folder = Path(str(importlib.resources.files("hyperguider.builtin_scenes")))
    except ModuleNotFoundError:  # hyperguider imported from a checkout: its top-level scenes/
        folder = Path(__file__).resolve().parents[1] / "scenes"
    path = folder / f"{name}.toml"
    if not path.is_file():
        raise ValueError(f"scene {name!r} is not a built-in scene: pass its TOML file")
    return path


def validate_path(
    doc: dict | str | Path,
    *,
    scene: ValidatorScene | str | Path | None = None,
    urdf: str | Path | None = None,
    rules: Sequence[str] = RULES,
    limits: Limits = Limits(),
) -> Report:
    """Check a `hyperguider-path` document (a dict or a file) against `rules`. The scene is
    built from `scene` (a TOML file, or a ValidatorScene built once for many documents) or the
    document's built-in scene, plus the document's virtual boxes;
    the robot from `urdf` or the document's built-in robot."""
    if not isinstance(doc, dict):
        doc = json.loads(Path(doc).read_text())
    if doc.get("format") != "hyperguider-path":
        raise ValueError("not a hyperguider-path document")
    from hyperguider.robot import package_share_dir, urdf_path  # locating files only

    boxes = doc.get("obstacles", [])
    if not isinstance(scene, ValidatorScene):
        scene = scene_from_toml(scene or _builtin_scene(doc["scene"]), boxes)
    elif boxes:
        scene = ValidatorScene(list(scene.solids), list(scene.meshes), scene.max_slope_deg)
        add_boxes(scene, boxes)
    urdf = urdf or urdf_path(doc["robot"])
    v = PathValidator(str(urdf), [str(package_share_dir())], scene=scene, limits=limits)
    legs = doc.get("legs", ("FL", "FR", "RL", "RR"))
    return v.check(doc["states"], doc["joint_names"], rules, legs)


def states_document(robot, states) -> tuple[list[dict], list[list[str]]]:
    """Plain state dicts (position, wxyz, joints, swing) and the legs' joint names, as the
    path document has them, from planner states."""
    out = []
    for s in states:
        quat = pin.Quaternion(np.asarray(s.rotation))
        out.append(
            {
                "position": np.asarray(s.position).tolist(),
                "wxyz": [quat.w, quat.x, quat.y, quat.z],
                "joints": np.asarray(s.joints).reshape(4, 3).tolist(),
                "swing": int(s.swing),
            }
        )
    return out, [list(leg.joint_names) for leg in robot.legs]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Check an exported hyperguider-path document.")
    ap.add_argument("path", help="a hyperguider-path JSON file")
    ap.add_argument("--scene", help="the scene's TOML (default: the document's built-in scene)")
    ap.add_argument("--urdf", help="the robot's URDF (default: the document's built-in robot)")
    args = ap.parse_args(argv)
    try:
        report = validate_path(args.path, scene=args.scene, urdf=args.urdf)
    except (OSError, ValueError, KeyError) as exc:
        print(f"error: {args.path}: {exc}", file=sys.stderr)
        return 2
    for f in report.failures:
        print(f)
    print(report.summary())
    return 1 if report.failures else 0


if __name__ == "__main__":
    sys.exit(main())
