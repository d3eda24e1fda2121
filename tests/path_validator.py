"""An independent check of exported paths: pinocchio + coal on their own copy of the robot and
the scene, sharing no code with the planner.

A state fails when a collision shape other than a foot's contact element is more than
`max_penetration` inside the scene, or fewer than three feet rest on a surface. A foot's
contact element is the set of shapes on its leg's last joint lying wholly within
`element_radius` of the exported foot point (a foot sphere, a foot mesh; not a shank that
reaches down to the sole). A foot rests on a surface when its contact element is within
`support_gap` of the scene.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin


@dataclass
class StateReport:
    index: int
    worst_shape: str = ""
    penetration: float = 0.0
    supporting: int = 4

    def ok(self, max_penetration: float) -> bool:
        return self.penetration <= max_penetration and self.supporting >= 3


@dataclass
class PathReport:
    states: list[StateReport] = field(default_factory=list)
    max_penetration: float = 0.005

    @property
    def failures(self) -> list[StateReport]:
        return [s for s in self.states if not s.ok(self.max_penetration)]

    @property
    def worst_penetration(self) -> float:
        return max((s.penetration for s in self.states), default=0.0)

    @property
    def min_support(self) -> int:
        return min((s.supporting for s in self.states), default=4)


def _hull(shape):
    verts = np.asarray(shape.vertices(), dtype=float)
    from scipy.spatial import ConvexHull

    hull = ConvexHull(verts)
    keep = hull.vertices
    remap = np.full(len(verts), -1, dtype=np.int64)
    remap[keep] = np.arange(len(keep))
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(hull.simplices), len(keep))
    bvh.addVertices(verts[keep])
    bvh.addTriangles(remap[hull.simplices])
    bvh.endModel()
    bvh.buildConvexRepresentation(False)
    return bvh.convex


def _points(shape) -> np.ndarray:
    """Points bounding a shape in its own frame (generous for round shapes)."""
    if isinstance(shape, coal.Sphere):
        r = shape.radius
        return np.concatenate([np.eye(3), -np.eye(3)]) * r
    if isinstance(shape, coal.ConvexBase):
        return np.asarray(shape.points(), dtype=float).reshape(-1, 3)
    shape.computeLocalAABB()
    lo, hi = np.asarray(shape.aabb_local.min_), np.asarray(shape.aabb_local.max_)
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )


class PathValidator:
    """Replays states of one URDF robot in one scene."""

    def __init__(
        self,
        urdf: str,
        package_dirs: Sequence[str],
        vertices: np.ndarray,
        faces: np.ndarray,
        boxes: Sequence[tuple[np.ndarray, np.ndarray, float]] = (),
        *,
        max_penetration: float = 0.005,
        element_radius: float = 0.06,
        support_gap: float = 0.01,
    ) -> None:
        self.model = pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())
        self.data = self.model.createData()
        geom = pin.buildGeomFromUrdf(self.model, urdf, pin.COLLISION, list(package_dirs))
        self.shapes = []
        for go in geom.geometryObjects:
            shape = go.geometry
            if isinstance(shape, coal.BVHModelBase):
                shape = _hull(shape)
            self.shapes.append((go.name, go.parentJoint, pin.SE3(go.placement), shape))
        bvh = coal.BVHModelOBBRSS()
        v = np.ascontiguousarray(vertices, dtype=float)
        f = np.ascontiguousarray(faces, dtype=np.int64)
        bvh.beginModel(len(f), len(v))
        bvh.addVertices(v)
        bvh.addTriangles(f)
        bvh.endModel()
        self.world = [(bvh, coal.Transform3s())]
        for center, size, yaw in boxes:
            c, s = np.cos(yaw), np.sin(yaw)
            R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            self.world.append(
                (coal.Box(*np.asarray(size, float)), coal.Transform3s(R, np.asarray(center, float)))
            )
        self.max_penetration = max_penetration
        self.element_radius = element_radius
        self.support_gap = support_gap

    def _q(self, state: dict, joint_names: Sequence[Sequence[str]]) -> np.ndarray:
        q = pin.neutral(self.model)
        w, x, y, z = state["wxyz"]
        q[:3] = state["position"]
        q[3:7] = [x, y, z, w]
        joints = np.asarray(state["joints"], dtype=float).reshape(4, 3)
        for leg, names in enumerate(joint_names):
            for k, name in enumerate(names):
                q[self.model.joints[self.model.getJointId(name)].idx_q] = joints[leg, k]
        return q

    def _penetration(self, shape, M: pin.SE3) -> float:
        tf = coal.Transform3s(M.rotation, M.translation)
        worst = 0.0
        for other, otf in self.world:
            req = coal.CollisionRequest()
            req.enable_contact = True
            req.num_max_contacts = 64
            res = coal.CollisionResult()
            if coal.collide(shape, tf, other, otf, req, res):
                for c in res.getContacts():
                    worst = max(worst, abs(float(c.penetration_depth)))
        return worst

    def _gap(self, shape, M: pin.SE3) -> float:
        tf = coal.Transform3s(M.rotation, M.translation)
        best = np.inf
        for other, otf in self.world:
            req = coal.DistanceRequest()
            res = coal.DistanceResult()
            best = min(best, float(coal.distance(shape, tf, other, otf, req, res)))
        return best

    def check(self, states: Sequence[dict], joint_names: Sequence[Sequence[str]]) -> PathReport:
        report = PathReport(max_penetration=self.max_penetration)
        last_joint = [self.model.getJointId(names[2]) for names in joint_names]
        for n, st in enumerate(states):
            q = self._q(st, joint_names)
            pin.forwardKinematics(self.model, self.data, q)
            feet = np.asarray(st["feet"], dtype=float).reshape(4, 3)
            r = StateReport(n)
            gaps = [np.inf] * 4
            for name, joint, placement, shape in self.shapes:
                M = self.data.oMi[joint] * placement
                leg = last_joint.index(joint) if joint in last_joint else -1
                if leg >= 0:
                    pts = _points(shape) @ M.rotation.T + M.translation
                    if np.linalg.norm(pts - feet[leg], axis=1).max() <= self.element_radius:
                        gaps[leg] = min(gaps[leg], self._gap(shape, M))
                        continue
                depth = self._penetration(shape, M)
                if depth > r.penetration:
                    r.penetration, r.worst_shape = depth, name
            r.supporting = int(sum(g <= self.support_gap for g in gaps))
            report.states.append(r)
        return report


def states_document(robot, states) -> tuple[list[dict], list[list[str]]]:
    """Plain state dicts (position, wxyz, joints, feet) and the legs' joint names, as the
    path document has them, from planner states."""
    out = []
    for s in states:
        quat = pin.Quaternion(np.asarray(s.rotation))
        out.append(
            {
                "position": np.asarray(s.position).tolist(),
                "wxyz": [quat.w, quat.x, quat.y, quat.z],
                "joints": np.asarray(s.joints).reshape(4, 3).tolist(),
                "feet": np.asarray(s.feet).tolist(),
            }
        )
    return out, [list(leg.joint_names) for leg in robot.legs]
