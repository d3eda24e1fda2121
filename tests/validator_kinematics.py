"""The independent validator's robot: pinocchio built from the URDF with a free-flyer root,
coal collision shapes (meshes as their convex hulls), its own feet and contact elements, and
the self-collision pairs (legs vs legs, legs vs trunk) less the SRDF's disabled pairs."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
from validator_scene import convex

ELEMENT_RADIUS = 0.06
"""A leg's contact element: its last-joint shapes lying wholly within this of the foot point."""


def _points(shape) -> np.ndarray:
    """Points bounding a shape in its own frame (generous for round shapes)."""
    if isinstance(shape, coal.Sphere):
        return np.concatenate([np.eye(3), -np.eye(3)]) * shape.radius
    if isinstance(shape, coal.ConvexBase):
        return np.asarray(shape.points(), dtype=float).reshape(-1, 3)
    shape.computeLocalAABB()
    lo, hi = np.asarray(shape.aabb_local.min_), np.asarray(shape.aabb_local.max_)
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )


def srdf_for(urdf: Path) -> Path | None:
    """example-robot-data keeps a robot's SRDF in `<robot>_description/srdf/`: the one named
    as the URDF, else the longest name the URDF's starts with (solo for solo12)."""
    folder = urdf.parent.parent / "srdf"
    names = sorted(folder.glob("*.srdf"), key=lambda p: -len(p.stem)) if folder.is_dir() else []
    for p in names:
        if p.stem == urdf.stem:
            return p
    return next((p for p in names if urdf.stem.startswith(p.stem)), None)


class ValidatorRobot:
    """One URDF robot whose legs are the given joint names (document order, hip to knee)."""

    def __init__(
        self, urdf: str, package_dirs: Sequence[str], joint_names: Sequence[Sequence[str]]
    ) -> None:
        self.model = model = pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())
        self.data = model.createData()
        geom = pin.buildGeomFromUrdf(model, urdf, pin.COLLISION, package_dirs=list(package_dirs))
        # Self-collision on the meshes as they are (their hulls overlap where the links do
        # not: Solo's trunk hull swallows its upper legs); against the scene, their hulls.
        self.self_geom = pin.GeometryModel(geom)
        for go in geom.geometryObjects:
            if isinstance(go.geometry, coal.BVHModelBase):
                go.geometry = convex(np.asarray(go.geometry.vertices(), float))
        self.geom = geom
        self.joint_names = [list(names) for names in joint_names]
        self.leg_names = [f"leg {k}" for k in range(4)]
        ids = [[model.getJointId(n) for n in names] for names in joint_names]
        missing = [n for names, js in zip(joint_names, ids, strict=True)
                   for n, j in zip(names, js, strict=True) if j >= model.njoints]  # fmt: skip
        if missing:
            raise ValueError(f"{urdf}: no joints named {', '.join(missing)}")
        self.idx_q = np.array([[model.joints[j].idx_q for j in js] for js in ids])
        self.idx_v = np.array([[model.joints[j].idx_v for j in js] for js in ids])
        self.lower = model.lowerPositionLimit[self.idx_q]
        self.upper = model.upperPositionLimit[self.idx_q]
        self.foot_frames = []
        for js in ids:
            frames = [k for k, f in enumerate(model.frames) if f.parentJoint == js[2]]
            far = max(frames, key=lambda k: np.linalg.norm(model.frames[k].placement.translation))
            self.foot_frames.append(far)
        leg_of = {j: leg for leg, js in enumerate(ids) for j in js}
        self.shapes = []  # (geometry index, name, leg of its contact element or -1, center, r)
        self.member = []  # per shape: leg index, 4 for the trunk, -1 for neither
        for i, go in enumerate(geom.geometryObjects):
            pts = _points(go.geometry)
            center = pts.mean(axis=0)
            radius = float(np.linalg.norm(pts - center, axis=1).max())
            leg = leg_of.get(go.parentJoint, -1)
            element = -1
            if leg >= 0 and go.parentJoint == ids[leg][2]:
                foot = model.frames[self.foot_frames[leg]].placement.translation
                in_joint = pts @ go.placement.rotation.T + go.placement.translation
                if np.linalg.norm(in_joint - foot, axis=1).max() <= ELEMENT_RADIUS:
                    element = leg
            self.shapes.append((i, go.name, element, center, radius))
            self.member.append(leg if leg >= 0 else (4 if go.parentJoint == 1 else -1))
        self._self_pairs(Path(urdf))

    def _self_pairs(self, urdf: Path) -> None:
        """Legs vs other legs and legs vs trunk, less adjacent links and the SRDF's pairs."""
        geom, parents = self.self_geom, self.model.parents
        objs = geom.geometryObjects
        for a in range(len(objs)):
            for b in range(a + 1, len(objs)):
                ma, mb = self.member[a], self.member[b]
                if ma < 0 or mb < 0 or ma == mb:
                    continue
                ja, jb = objs[a].parentJoint, objs[b].parentJoint
                if parents[ja] == jb or parents[jb] == ja:
                    continue
                geom.addCollisionPair(pin.CollisionPair(a, b))
        self.srdf = srdf_for(urdf)
        if self.srdf is not None:
            pin.removeCollisionPairs(self.model, geom, str(self.srdf))
        self.gdata = pin.GeometryData(self.geom)
        self.self_data = pin.GeometryData(geom)
        for req in self.self_data.collisionRequests:
            req.enable_contact = True
            req.num_max_contacts = 4

    def configuration(self, state: dict) -> np.ndarray:
        q = pin.neutral(self.model)
        w, x, y, z = (float(v) for v in state["wxyz"])
        quat = np.array([x, y, z, w])
        q[:3] = np.asarray(state["position"], float)
        q[3:7] = quat / np.linalg.norm(quat)
        q[self.idx_q] = np.asarray(state["joints"], dtype=float).reshape(4, 3)
        return q

    def leg_joints(self, q: np.ndarray) -> np.ndarray:
        return q[self.idx_q].copy()

    def place(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics: the four foot points and the whole-body centre of mass."""
        com = pin.centerOfMass(self.model, self.data, q).copy()
        pin.updateFramePlacements(self.model, self.data)
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.gdata)
        pin.updateGeometryPlacements(self.model, self.data, self.self_geom, self.self_data)
        feet = np.array([self.data.oMf[k].translation for k in self.foot_frames])
        return feet, com

    def placed_shapes(self):
        """(shape, transform, world centre, radius, name, contact element's leg or -1) of
        every collision shape, after `place`."""
        for i, name, element, center, radius in self.shapes:
            M = self.gdata.oMg[i]
            tf = coal.Transform3s(M.rotation, M.translation)
            yield self.geom.geometryObjects[i].geometry, tf, M.act(center), radius, name, element

    def limit_violations(self, joints: np.ndarray, tol: float):
        for leg, k in zip(*np.nonzero((joints < self.lower - tol) | (joints > self.upper + tol)),
                          strict=True):  # fmt: skip
            yield int(leg), int(k), float(joints[leg, k]), self.lower[leg, k], self.upper[leg, k]

    def self_collision(self) -> tuple[int, float, tuple[str, str]]:
        """After `place`: how many checked pairs intersect, the deepest penetration coal
        reports (mesh against mesh reports none) and the names of that pair."""
        pin.computeCollisions(self.self_geom, self.self_data, False)
        count, worst, pair = 0, 0.0, ("", "")
        objs = self.self_geom.geometryObjects
        for k, res in enumerate(self.self_data.collisionResults):
            if res.isCollision():
                count += 1
                depth = max(abs(float(c.penetration_depth)) for c in res.getContacts())
                if count == 1 or depth > worst:
                    cp = self.self_geom.collisionPairs[k]
                    worst, pair = depth, (objs[cp.first].name, objs[cp.second].name)
        return count, worst, pair
