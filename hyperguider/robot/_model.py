"""A quadruped read from a URDF: legs and feet found from the kinematic tree (`legs`), the
collision geometry (`geometry`), a nominal stance and the trunk-height band the legs allow
(`stance`).

The `Quadruped` is the fixed description, built once per URDF and cached (pinocchio's Model);
scratch state for computations lives in per-thread `RobotWorkspace`s (pinocchio's Data)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from hyperguider.errors import RobotError
from hyperguider.mapping.standable import Standability
from hyperguider.robot import _kinematics as kin
from hyperguider.robot._workspace import RobotWorkspace
from hyperguider.robot.geometry import collision_geometry, local_corners, support_points
from hyperguider.robot.legs import Leg, ball_feet, find_legs, frozen, trunk_frame
from hyperguider.robot.self_collision import SelfCollisionPairs
from hyperguider.robot.sole import checked_shapes
from hyperguider.robot.stance import max_step, scan_band, srdf_standing, translation

COMFORT_BAND = 0.3
"""Half-width of the global planner's trunk-height band, as a fraction of standing height."""


class Quadruped:
    """The fixed description of a quadruped, built once per URDF (see `load_robot`)."""

    def __init__(self, path: Path, name: str) -> None:
        self.name = name
        """Built-in name, or the URDF file's stem."""
        self.urdf_path = path
        """The URDF it was read from."""
        try:
            self.model: pin.Model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
        except Exception as exc:  # pinocchio raises RuntimeError/ValueError on malformed XML
            raise RobotError(f"cannot read URDF {path}: {exc}") from exc
        self.legs: tuple[Leg, Leg, Leg, Leg] = find_legs(self.model, path)
        """The four legs, ordered FL, FR, RL, RR."""
        self._chains = [
            kin.pack_chain(g.placements, g.axes, g.foot_offset, g.lower, g.upper, g.reach)
            for g in self.legs
        ]
        self.trunk_frame: int = trunk_frame(self.model)
        """Pinocchio frame id of the trunk (the root link, whose pose the free flyer sets)."""
        self.joint_q_index = np.array([i for leg in self.legs for i in leg.q_index], dtype=np.intp)
        """(12,) indices of the leg joints (legs in order, hip to knee) in pinocchio's q."""
        self.lower = np.concatenate([leg.lower for leg in self.legs])
        """(12,) lower joint limits in leg order."""
        self.upper = np.concatenate([leg.upper for leg in self.legs])
        """(12,) upper joint limits."""
        geo = collision_geometry(self.model, path, self.legs)
        balls = ball_feet(self.model, self.legs, geo.model, geo.contact_element)
        if any(a is not b for a, b in zip(balls, self.legs, strict=True)):
            self.legs = balls  # type: ignore[assignment]
            self._chains = [
                kin.pack_chain(g.placements, g.axes, g.foot_offset, g.lower, g.upper, g.reach)
                for g in self.legs
            ]
            geo = collision_geometry(self.model, path, self.legs)
        self.geometry: pin.GeometryModel = geo.model
        """The checked collision shapes (coal), meshes as convex hulls."""
        self.geometry_links = geo.links
        """Link name per shape."""
        self.geometry_leg = geo.leg
        """(G,) leg index per shape, -1 for the trunk."""
        self.geometry_is_foot = geo.contact_element
        """(G,) bool: the shape is a foot's contact element (see `robot.sole` for what it may
        touch)."""
        self.geometry_on_last_link = geo.on_last_link
        """(G,) bool: the shape moves with its leg's last joint."""
        self.foot_balls = frozen(geo.foot_balls)
        """(4, 4): each foot's contact ball (centre in the last joint frame, radius): the
        foot patch in which a standing foot's sole may touch the ground (`robot.sole`)."""
        self.checked = checked_shapes(
            geo.model,
            geo.links,
            geo.leg,
            geo.contact_element,
            geo.on_last_link,
            self.foot_balls,
            np.stack([leg.foot_offset for leg in self.legs]),
        )
        """The shapes collided against the world: `geometry` with each shank that reaches
        into its foot's contact ball cut in two, the tip joining the foot's sole
        (`robot.sole`)."""
        self._corners = np.stack([local_corners(g.geometry) for g in self.geometry.geometryObjects])
        self._support = support_points(self.geometry)
        self._support_in_ball = self._points_in_foot_balls()
        self._build_stance()
        self.self_pairs = SelfCollisionPairs(
            self.model,
            self.geometry,
            geo.links,
            geo.leg,
            path,
            [self.nominal_q, pin.neutral(self.model)],
        )
        """The shape pairs checked for self-collision (`robot.self_collision`)."""

    # ----------------------------------------------------------------- configuration vectors
    def configuration(self, trunk_pose: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """Pinocchio q (nq,) from a 4x4 world trunk pose and 12 joint angles in leg order."""
        # Writable C-contiguous copies: a read-only or strided argument would be a second
        # numba build of the kernel (seconds; tests/test_numba_warm.py counts them).
        T = np.array(trunk_pose, dtype=float, order="C")
        j = np.array(joints, dtype=float, order="C").reshape(-1)
        if T.shape != (4, 4) or j.shape != (12,):
            raise RobotError(f"need a 4x4 trunk pose and 12 joints, got {T.shape} and {j.shape}")
        q = np.empty(self.model.nq)
        kin.configuration(T, j, self.joint_q_index, q)
        return q

    def split_configuration(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(4x4 world trunk pose, 12 joint angles in leg order) from a pinocchio q."""
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (self.model.nq,):
            raise RobotError(f"q must have {self.model.nq} entries, got {q.shape}")
        return pin.XYZQUATToSE3(q[:7]).homogeneous, q[self.joint_q_index].copy()

    def feet_in_trunk(self, joints: np.ndarray) -> np.ndarray:
        """(4, 3) foot positions in the trunk frame for 12 joint angles."""
        j = np.asarray(joints, dtype=float).reshape(4, 3)
        return np.stack([kin.leg_fk(self._chains[i], j[i].copy()) for i in range(4)])

    # ---------------------------------------------------------------------------- stance
    def height_band(self) -> tuple[float, float]:
        """(h_min, h_max): trunk heights above flat ground at which the nominal footprint stays
        reachable with margin and no non-foot link touches the ground. h_max is the paper's
        maximum standing height h_th."""
        return self._band

    def comfort_band(self) -> tuple[float, float]:
        """(low, high) trunk heights the global planner aims for: the kinematic band cut to
        the nominal standing height ± COMFORT_BAND of it."""
        h_min, h_max = self._band
        d = COMFORT_BAND * self.standing_height
        return max(h_min, self.standing_height - d), min(h_max, self.standing_height + d)

    @property
    def footprint_radius(self) -> float:
        """Horizontal distance from the trunk centre to the farthest nominal foot (or the
        trunk's half-width, whichever is larger)."""
        feet = float(np.linalg.norm(self.nominal_feet_in_trunk[:, :2], axis=1).max())
        return max(feet, float(self.trunk_half_extents[1]))

    def standability(self, voxel_size: float) -> Standability:
        """What a voxel map needs to mark cells standable for this robot, for one voxel size.

        The global planner's band is the comfortable part of the kinematic band: within
        COMFORT_BAND x standing height of the nominal stance (a trunk crouched to h_min or
        stretched to h_th leaves the gait no room to step, and every such cell costs the local
        planner a replan request). Heights in a Standability are measured from the top face of
        the supporting voxel, which lies half a voxel above a surface at a multiple of the
        voxel size (the planning grid is shifted so), so the band moves down by half a voxel;
        the local planner puts the trunk at the cell centre, so no widening is needed."""
        vs = float(voxel_size)
        if not (math.isfinite(vs) and vs > 0):
            raise RobotError(f"voxel_size must be a positive number, got {voxel_size!r}")
        h_min, h_max = self.comfort_band()
        return Standability(
            h_min=max(0.0, h_min - vs / 2),
            h_max=max(0.0, h_max - vs / 2),
            clearance=float(self.trunk_top),
            # The body envelope: as wide as the stance and the trunk really are (a footprint
            # radius closes 0.5 m doorways to go1), over the whole height from what the feet
            # step onto up to the trunk's top (so a low box beside the path is seen).
            body_radius=self.body_half_width,
            rise=self.step_rise,
        )

    def workspace(self) -> RobotWorkspace:
        """Fresh scratch buffers (pinocchio Data, collision data) for one thread."""
        return RobotWorkspace(self)

    def __repr__(self) -> str:
        lo, hi = self._band
        return (
            f"Quadruped({self.name!r}, standing_height={self.standing_height:.3f}, "
            f"band=({lo:.3f}, {hi:.3f}))"
        )

    # ---------------------------------------------------------------------- internals
    def _seeds(self, leg: int) -> np.ndarray:
        return self._fallback_seeds[leg]

    def _ik(self, leg: int, target: np.ndarray, seeds: np.ndarray) -> tuple[np.ndarray, bool]:
        return kin.leg_ik(self._chains[leg], target, seeds, kin.IK_TOL)

    def _points_in_foot_balls(self) -> np.ndarray:
        """(P,) bool: support points of non-element last-link shapes inside their foot ball."""
        pts, owner, _ = self._support
        out = np.zeros(len(pts), dtype=bool)
        for g, go in enumerate(self.geometry.geometryObjects):
            if not self.geometry_on_last_link[g] or self.geometry_is_foot[g]:
                continue
            mine = owner == g
            local = pts[mine] @ go.placement.rotation.T + go.placement.translation
            ball = self.foot_balls[self.geometry_leg[g]]
            out[mine] = np.linalg.norm(local - ball[:3], axis=1) <= ball[3]
        return out

    def _lowest_points(self, q: np.ndarray, data: pin.Data, gdata: pin.GeometryData) -> np.ndarray:
        """Lowest world z of each collision shape at configuration q."""
        pin.forwardKinematics(self.model, data, q)
        pin.updateGeometryPlacements(self.model, data, self.geometry, gdata)
        omg = gdata.oMg  # bind once: each attribute access may build a fresh vector
        rz = np.stack([m.rotation[2].copy() for m in omg])
        tz = np.array([m.translation[2] for m in omg])
        pts, owner, rad = self._support
        z = np.einsum("pj,pj->p", rz[owner], pts) + tz[owner] - rad
        # Points inside a foot's contact ball are the foot touching down, not a shank.
        z = np.where(self._support_in_ball, np.inf, z)
        out = np.full(len(tz), np.inf)
        np.minimum.at(out, owner, z)
        return out

    def sole_drops(self, q: np.ndarray, data: pin.Data, gdata: pin.GeometryData) -> np.ndarray:
        """(4,) how far (m) each foot's contact element reaches below its foot point at
        configuration q. `sole_offset` is this at the standing pose; where the foot point is
        not the centre of a round foot (ANYmal's sits 2.3 cm below its sphere's centre) it
        changes as the shank tilts, and a foothold planned with `sole_offset` sinks the foot
        into the tread or lifts it off (`crawl` corrects each touch-down with this)."""
        low = self._lowest_points(q, data, gdata)
        out = np.empty(4)
        for i, leg in enumerate(self.legs):
            mine = self.geometry_is_foot & (self.geometry_leg == i)
            z = (pin.updateFramePlacement(self.model, data, leg.foot_frame) * leg.ball_shift)[2]
            out[i] = z - (low[mine].min() if mine.any() else z)
        return out

    def _build_stance(self) -> None:
        model = self.model
        data = model.createData()
        gdata = pin.GeometryData(self.geometry)
        mids = [np.clip((g.lower + g.upper) / 2, -1.0, 1.0) for g in self.legs]
        # Last-resort seeds spread over each joint's range (quarter points, 8 combinations).
        spread = []
        for g in self.legs:
            lo, hi = np.maximum(g.lower, -math.pi), np.minimum(g.upper, math.pi)
            qs = [lo + f * (hi - lo) for f in (0.25, 0.75)]
            spread.append(
                np.array(
                    [[qs[a][0], qs[b][1], qs[c][2]] for a in (0, 1) for b in (0, 1) for c in (0, 1)]
                )
            )
        srdf = srdf_standing(self.urdf_path, model, self.legs)
        seeds0 = srdf if srdf is not None else np.concatenate(mids)
        # Footprint: the SRDF standing pose's feet (levelled), else the zero pose's feet xy.
        init = srdf if srdf is not None else np.zeros(12)
        feet0 = self.feet_in_trunk(init)
        self._fallback_seeds = [np.stack([seeds0[3 * i : 3 * i + 3], mids[i]]) for i in range(4)]
        low = self._lowest_points(self.configuration(np.eye(4), init), data, gdata)
        foot_low = feet0[:, 2].copy()
        for i in range(4):
            mine = self.geometry_is_foot & (self.geometry_leg == i)
            if mine.any():
                foot_low[i] = low[mine].min()
        self.sole_offset = float(max(0.0, np.mean(feet0[:, 2] - foot_low)))
        """Height of the foot point above the ground when the foot stands on it (m)."""
        xy = feet0[:, :2].copy()
        h_guess = float(-np.mean(feet0[:, 2]) + self.sole_offset) if srdf is not None else None
        self._band, h_nom = scan_band(self, xy, h_guess, data, gdata)
        joints, ok = self._stance_joints(xy, h_nom, seeds0)
        if not ok.all():
            raise RobotError(f"{self.urdf_path}: no standing configuration found for the footprint")
        self.nominal_joints = frozen(joints)
        """(12,) standing joint angles in leg order (levelled feet at standing_height)."""
        self.standing_height = float(h_nom)
        """Nominal trunk height above flat ground (m)."""
        self.nominal_q = frozen(self.configuration(translation(0.0, 0.0, h_nom), joints))
        """Pinocchio q of the robot standing at the world origin on flat ground z = 0."""
        self.nominal_feet_in_trunk = frozen(self.feet_in_trunk(joints))
        """(4, 3) foot points in the trunk frame when standing."""
        self._fallback_seeds = [
            np.vstack([joints[3 * i : 3 * i + 3], mids[i], spread[i]]) for i in range(4)
        ]

        # Trunk extents from the shapes attached to the root joint (else the hips' spread).
        trunk = [i for i, go in enumerate(self.geometry.geometryObjects) if go.parentJoint == 1]
        q_id = self.configuration(np.eye(4), joints)
        pin.forwardKinematics(model, data, q_id)
        pin.updateGeometryPlacements(model, data, self.geometry, gdata)
        omg = gdata.oMg
        if trunk:
            pts = np.concatenate(
                [
                    self._corners[i] @ omg[i].rotation.copy().T + omg[i].translation.copy()
                    for i in trunk
                ]
            )
        else:
            hips = np.stack([g.hip_in_trunk for g in self.legs])
            pts = np.concatenate([hips, hips * [1, 1, 0] + [0, 0, 0.05], hips - [0, 0, 0.05]])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        self.trunk_center = frozen((lo + hi) / 2)
        """(3,) centre of the trunk's bounding box in the trunk frame."""
        self.trunk_half_extents = frozen((hi - lo) / 2)
        """(3,) half sizes of the trunk's bounding box (m), trunk frame axes."""
        self.trunk_top = float(hi[2])
        """Height of the trunk's top above the trunk frame origin (m)."""
        self.trunk_bottom = float(lo[2])
        """z of the trunk's bottom in the trunk frame (negative: below the origin)."""
        self.max_step_height = max_step(self, h_nom)
        """Estimated highest step (m) a swing foot can be put on from the standing pose."""
        # 60 % of the highest lift, or 0.3 standing heights for long-legged robots whose body
        # spans two stair treads (hyq), never above half the standing height.
        self.step_rise = float(min(max(0.6 * self.max_step_height, 0.3 * h_nom), 0.5 * h_nom))
        """Terrain up to this height (m) above the ground under the trunk is something the
        feet step onto (stairs); anything higher within the body envelope is an obstacle."""
        pin.forwardKinematics(model, data, q_id)
        pin.updateGeometryPlacements(model, data, self.geometry, gdata)
        pts, owner, rad = self._support
        omg = gdata.oMg
        side = [
            abs(omg[int(g)].rotation[1] @ p + omg[int(g)].translation[1]) + r
            for p, g, r in zip(pts, owner, rad, strict=True)
        ]
        self.body_half_width = float(max(max(side), self.trunk_half_extents[1]))
        """Half the robot's width standing (m): trunk, legs and feet, in the trunk frame."""

    def _stance_joints(
        self, xy: np.ndarray, h: float, seeds: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        joints = np.empty(12)
        ok = np.zeros(4, dtype=bool)
        for i in range(4):
            target = np.array([xy[i, 0], xy[i, 1], -h + self.sole_offset])
            s = np.vstack([seeds[3 * i : 3 * i + 3], self._fallback_seeds[i]])
            joints[3 * i : 3 * i + 3], ok[i] = self._ik(i, target, s)
        return joints, ok
