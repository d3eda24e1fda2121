"""A quadruped read from a URDF: legs and feet found from the kinematic tree, a nominal stance,
the trunk-height band the legs allow, and the collision geometry.

The `Quadruped` is the fixed description, built once per URDF and cached (pinocchio's Model);
scratch state for computations lives in per-thread `RobotWorkspace`s (pinocchio's Data)."""

from __future__ import annotations

import math
import os
import threading
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull, QhullError

from hyperguider.errors import RobotError
from hyperguider.robot import _kinematics as kin
from hyperguider.robot._catalog import _ROBOTS, package_share_dir, urdf_path

if TYPE_CHECKING:
    from hyperguider.mapping.standable import Standability
    from hyperguider.robot._workspace import RobotWorkspace

_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_UNIT_AXES = {
    "JointModelRX": (1.0, 0.0, 0.0),
    "JointModelRY": (0.0, 1.0, 0.0),
    "JointModelRZ": (0.0, 0.0, 1.0),
}
LEG_NAMES = ("FL", "FR", "RL", "RR")
"""Leg order everywhere (front-left, front-right, rear-left, rear-right)."""

_TINY = 0.01  # collision shapes smaller than this (m) are sensor placeholders: dropped
_IK_TOL = 1e-6  # metres


def _frozen(a: Any) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Leg:
    """One leg: three revolute joints from the trunk to a foot."""

    name: str
    """"FL", "FR", "RL" or "RR", from the hip's position in the trunk frame (not from names)."""
    joint_names: tuple[str, str, str]
    """URDF joint names, hip to knee."""
    joint_ids: tuple[int, int, int]
    """Pinocchio joint ids."""
    q_index: tuple[int, int, int]
    """Indices of the three angles in pinocchio's configuration vector q."""
    v_index: tuple[int, int, int]
    """Indices in pinocchio's velocity vector."""
    hip_frame: int
    """Pinocchio frame id of the first joint."""
    foot_frame: int
    """Pinocchio frame id of the foot (the frame farthest down the last link)."""
    lower: np.ndarray
    """(3,) lower joint limits (rad) from the URDF."""
    upper: np.ndarray
    """(3,) upper joint limits (rad)."""
    hip_in_trunk: np.ndarray
    """(3,) first joint's position in the trunk frame."""
    placements: np.ndarray
    """(3, 4, 4) each joint's placement in its parent joint frame (the first: in the trunk)."""
    axes: np.ndarray
    """(3, 3) each joint's axis in its own frame."""
    foot_offset: np.ndarray
    """(3,) the foot point in the last joint's frame."""
    reach: float
    """Upper bound on the hip-to-foot distance (sum of link offsets)."""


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
        self.legs: tuple[Leg, Leg, Leg, Leg] = _find_legs(self.model, path)
        """The four legs, ordered FL, FR, RL, RR."""
        self._chains = [
            kin.pack_chain(g.placements, g.axes, g.foot_offset, g.lower, g.upper, g.reach)
            for g in self.legs
        ]
        self.trunk_frame: int = _trunk_frame(self.model)
        """Pinocchio frame id of the trunk (the root link, whose pose the free flyer sets)."""
        self.joint_q_index = np.array([i for leg in self.legs for i in leg.q_index], dtype=np.intp)
        """(12,) indices of the leg joints (legs in order, hip to knee) in pinocchio's q."""
        self.lower = np.concatenate([leg.lower for leg in self.legs])
        """(12,) lower joint limits in leg order."""
        self.upper = np.concatenate([leg.upper for leg in self.legs])
        """(12,) upper joint limits."""
        self.geometry, self.geometry_links, self.geometry_leg, self.geometry_is_foot = (
            _collision_geometry(self.model, path, self.legs)
        )
        self._corners = np.stack(
            [_local_corners(g.geometry) for g in self.geometry.geometryObjects]
        )
        self._support = _support_points(self.geometry)
        self._build_stance()

    # ----------------------------------------------------------------- configuration vectors
    def configuration(self, trunk_pose: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """Pinocchio q (nq,) from a 4x4 world trunk pose and 12 joint angles in leg order."""
        T = np.asarray(trunk_pose, dtype=float)
        j = np.asarray(joints, dtype=float).reshape(-1)
        if T.shape != (4, 4) or j.shape != (12,):
            raise RobotError(f"need a 4x4 trunk pose and 12 joints, got {T.shape} and {j.shape}")
        q = np.zeros(self.model.nq)
        q[:7] = pin.SE3ToXYZQUAT(pin.SE3(T[:3, :3], T[:3, 3]))
        q[self.joint_q_index] = j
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
        from hyperguider.mapping.standable import Standability

        vs = float(voxel_size)
        if not (math.isfinite(vs) and vs > 0):
            raise RobotError(f"voxel_size must be a positive number, got {voxel_size!r}")
        h_min, h_max = self.comfort_band()
        return Standability(
            h_min=max(0.0, h_min - vs / 2),
            h_max=max(0.0, h_max - vs / 2),
            clearance=float(self.trunk_top),
            # The legs reach out to the feet: keep the whole footprint clear at trunk height,
            # not only the trunk (else every box next to the path costs replan requests).
            body_radius=self.footprint_radius,
        )

    def workspace(self) -> RobotWorkspace:
        """Fresh scratch buffers (pinocchio Data, collision data) for one thread."""
        from hyperguider.robot._workspace import RobotWorkspace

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
        return kin.leg_ik(self._chains[leg], target, seeds, _IK_TOL)

    def _lowest_points(self, q: np.ndarray, data: pin.Data, gdata: pin.GeometryData) -> np.ndarray:
        """Lowest world z of each collision shape at configuration q."""
        pin.forwardKinematics(self.model, data, q)
        pin.updateGeometryPlacements(self.model, data, self.geometry, gdata)
        omg = gdata.oMg  # bind once: each attribute access may build a fresh vector
        rz = np.stack([m.rotation[2].copy() for m in omg])
        tz = np.array([m.translation[2] for m in omg])
        pts, owner, rad = self._support
        z = np.einsum("pj,pj->p", rz[owner], pts) + tz[owner] - rad
        out = np.full(len(tz), np.inf)
        np.minimum.at(out, owner, z)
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
        srdf = _srdf_standing(self.urdf_path, model, self.legs)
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
        # Shapes of the last link that reach the sole plane in the stance (a shank mesh that
        # includes the foot) touch the ground by design: treat them as the foot.
        for g in range(self.geometry.ngeoms):
            i = self.geometry_leg[g]
            if i >= 0 and not self.geometry_is_foot[g]:
                last = self.geometry.geometryObjects[g].parentJoint == self.legs[i].joint_ids[2]
                if last and low[g] <= foot_low[i] + 0.005:
                    self.geometry_is_foot[g] = True
        xy = feet0[:, :2].copy()
        h_guess = float(-np.mean(feet0[:, 2]) + self.sole_offset) if srdf is not None else None
        self._band, h_nom = _scan_band(self, xy, h_guess, data, gdata)
        joints, ok = self._stance_joints(xy, h_nom, seeds0)
        if not ok.all():
            raise RobotError(f"{self.urdf_path}: no standing configuration found for the footprint")
        self.nominal_joints = _frozen(joints)
        """(12,) standing joint angles in leg order (levelled feet at standing_height)."""
        self.standing_height = float(h_nom)
        """Nominal trunk height above flat ground (m)."""
        self.nominal_q = _frozen(self.configuration(_translation(0.0, 0.0, h_nom), joints))
        """Pinocchio q of the robot standing at the world origin on flat ground z = 0."""
        self.nominal_feet_in_trunk = _frozen(self.feet_in_trunk(joints))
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
        self.trunk_center = _frozen((lo + hi) / 2)
        """(3,) centre of the trunk's bounding box in the trunk frame."""
        self.trunk_half_extents = _frozen((hi - lo) / 2)
        """(3,) half sizes of the trunk's bounding box (m), trunk frame axes."""
        self.trunk_top = float(hi[2])
        """Height of the trunk's top above the trunk frame origin (m)."""
        self.trunk_bottom = float(lo[2])
        """z of the trunk's bottom in the trunk frame (negative: below the origin)."""
        self.max_step_height = _max_step(self, h_nom)
        """Estimated highest step (m) a swing foot can be put on from the standing pose."""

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


def _translation(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _scan_band(
    robot: Quadruped, xy: np.ndarray, h_guess: float | None, data: pin.Data, gdata: pin.GeometryData
) -> tuple[tuple[float, float], float]:
    """Trunk heights (level trunk, fixed footprint) where every foot can still move by a margin
    in x and z and nothing but the feet is below the ground; returns ((h_min, h_max), h_nominal)."""
    reach = min(g.reach for g in robot.legs)
    margin = 0.05 * reach
    step = 0.002
    heights = np.arange(step, reach + robot.sole_offset, step)
    offsets = np.array(
        [[0, 0, 0], [margin, 0, 0], [-margin, 0, 0], [0, 0, margin], [0, 0, -margin]], dtype=float
    )
    seeds = [robot._seeds(i).copy() for i in range(4)]
    ok = np.zeros(len(heights), dtype=bool)
    non_foot = ~robot.geometry_is_foot
    for n, h in enumerate(heights):
        joints = np.empty(12)
        good = True
        for i in range(4):
            base = np.array([xy[i, 0], xy[i, 1], -h + robot.sole_offset])
            for k, off in enumerate(offsets):
                q3, fine = robot._ik(i, base + off, seeds[i])
                if not fine:
                    good = False
                    break
                if k == 0:
                    joints[3 * i : 3 * i + 3] = q3
            if not good:
                break
        if good:
            q = robot.configuration(_translation(0, 0, h), joints)
            low = robot._lowest_points(q, data, gdata)
            good = bool(np.all(low[non_foot] > 0.002)) if non_foot.any() else True
        ok[n] = good
    if not ok.any():
        raise RobotError(
            f"{robot.urdf_path}: the legs cannot hold the trunk level over the footprint at any "
            "height (is this a standing quadruped?)"
        )
    # Contiguous runs of feasible heights; take the one holding the guess, else the longest.
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
    runs = list(zip(edges[::2], edges[1::2], strict=True))
    chosen = max(runs, key=lambda r: r[1] - r[0])
    if h_guess is not None:
        for a, b in runs:
            if heights[a] - step <= h_guess <= heights[b - 1] + step:
                chosen = (a, b)
    h_min, h_max = float(heights[chosen[0]]), float(heights[chosen[1] - 1])
    if h_guess is None or not (h_min <= h_guess <= h_max):
        h_guess = h_min + 0.7 * (h_max - h_min)
    return (h_min, h_max), float(h_guess)


def _max_step(robot: Quadruped, h: float) -> float:
    """Highest lift (m) of each foot straight up from its stance point, kept below the trunk's
    belly; the minimum over the legs."""
    best = []
    for i in range(4):
        base = robot.nominal_feet_in_trunk[i].copy()
        limit = robot.trunk_bottom - base[2]  # foot point may rise at most to the belly
        seeds = np.vstack([robot.nominal_joints[3 * i : 3 * i + 3], robot._seeds(i)])
        lift = 0.0
        for dz in np.arange(0.005, max(limit, 0.0) + 1e-9, 0.005):
            q3, ok = robot._ik(i, base + [0, 0, dz], seeds)
            if not ok:
                break
            seeds[0] = q3
            lift = float(dz)
        best.append(lift)
    return float(min(best))


# ----------------------------------------------------------------------- leg detection
def _joint_axis(joint: Any) -> np.ndarray:
    short = joint.shortname()
    if short in _UNIT_AXES:
        return np.array(_UNIT_AXES[short])
    axis = np.asarray(joint.extract().axis, dtype=float)
    return axis / np.linalg.norm(axis)


def _find_legs(model: pin.Model, path: Path) -> tuple[Leg, Leg, Leg, Leg]:
    children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for j in range(2, model.njoints):
        children[model.parents[j]].append(j)
    chains: list[list[int]] = []
    problems: list[str] = []
    for start in children[1]:
        chain = [start]
        while len(children[chain[-1]]) == 1:
            chain.append(children[chain[-1]][0])
        kinds = [model.joints[j].shortname() for j in chain]
        if children[chain[-1]]:
            problems.append(f"the chain from {model.names[start]} branches")
        elif len(chain) != 3 or any(k not in _REVOLUTE for k in kinds):
            problems.append(
                f"the chain from {model.names[start]} has {len(chain)} joints ({', '.join(kinds)})"
            )
        else:
            chains.append(chain)
    if len(chains) != 4 or problems:
        detail = "; ".join(problems) if problems else "no other chains"
        raise RobotError(
            f"{path} is not a quadruped: need exactly four chains of 3 revolute joints from the "
            f"trunk, found {len(chains)} ({detail})"
        )
    legs = []
    for chain in chains:
        last = chain[-1]
        foot_frame = _foot_frame(model, last)
        if foot_frame is None:
            raise RobotError(
                f"{path}: the leg ending at joint {model.names[last]} has no foot link "
                "(a link fixed below the last joint)"
            )
        placements = np.stack([model.jointPlacements[j].homogeneous for j in chain])
        foot = model.frames[foot_frame].placement.translation.copy()
        reach = float(
            sum(np.linalg.norm(placements[k, :3, 3]) for k in (1, 2)) + np.linalg.norm(foot)
        )
        idx_q = tuple(int(model.joints[j].idx_q) for j in chain)
        lower = model.lowerPositionLimit[list(idx_q)].copy()
        upper = model.upperPositionLimit[list(idx_q)].copy()
        bad = ~np.isfinite(lower) | ~np.isfinite(upper) | (lower >= upper)
        lower[bad], upper[bad] = -math.pi, math.pi
        lower, upper = np.maximum(lower, -2 * math.pi), np.minimum(upper, 2 * math.pi)
        legs.append(
            dict(
                joint_names=tuple(model.names[j] for j in chain),
                joint_ids=tuple(chain),
                q_index=idx_q,
                v_index=tuple(int(model.joints[j].idx_v) for j in chain),
                hip_frame=int(model.getFrameId(model.names[chain[0]], pin.JOINT)),
                foot_frame=int(foot_frame),
                lower=_frozen(lower),
                upper=_frozen(upper),
                hip_in_trunk=_frozen(placements[0, :3, 3]),
                placements=_frozen(placements),
                axes=_frozen(np.stack([_joint_axis(model.joints[j]) for j in chain])),
                foot_offset=_frozen(foot),
                reach=reach,
            )
        )
    # Front/rear from hip x, left/right from hip y within each pair.
    order = sorted(range(4), key=lambda i: -legs[i]["hip_in_trunk"][0])
    front, rear = order[:2], order[2:]
    xs = [legs[i]["hip_in_trunk"][0] for i in order]
    if xs[1] - xs[2] < 1e-6:
        raise RobotError(f"{path}: cannot tell front from rear hips (hip x positions {xs})")
    named = []
    for pair, prefix in ((front, "F"), (rear, "R")):
        left, right = sorted(pair, key=lambda i: -legs[i]["hip_in_trunk"][1])
        if legs[left]["hip_in_trunk"][1] - legs[right]["hip_in_trunk"][1] < 1e-6:
            raise RobotError(f"{path}: cannot tell left from right {prefix} hips")
        named += [(prefix + "L", left), (prefix + "R", right)]
    return tuple(Leg(name=n, **legs[i]) for n, i in named)  # type: ignore[return-value]


def _foot_frame(model: pin.Model, joint: int) -> int | None:
    """The link frame on `joint` farthest from the joint axis origin (the leaf foot link)."""
    best, best_d = None, 1e-6
    for fid, f in enumerate(model.frames):
        if f.parentJoint != joint or f.type != pin.FrameType.BODY:
            continue
        d = float(np.linalg.norm(f.placement.translation))
        if d > best_d:
            best, best_d = fid, d
    return best


def _trunk_frame(model: pin.Model) -> int:
    for fid, f in enumerate(model.frames):
        if f.parentJoint == 1 and f.type == pin.FrameType.BODY:
            return fid
    return int(model.getFrameId(model.names[1]))


def _srdf_standing(path: Path, model: pin.Model, legs: tuple[Leg, ...]) -> np.ndarray | None:
    """12 joint angles from a 'standing' group_state in an SRDF shipped beside the URDF."""
    names = [n for leg in legs for n in leg.joint_names]
    candidates = sorted((path.parent.parent / "srdf").glob("*.srdf"))
    for srdf in candidates:
        try:
            root = ET.parse(srdf).getroot()
        except (ET.ParseError, OSError):
            continue
        states = sorted(root.iter("group_state"), key=lambda s: s.get("name") != "standing")
        for state in states:
            values = {j.get("name"): j.get("value") for j in state.iter("joint")}
            if all(n in values for n in names):
                try:
                    joints = np.array([float(values[n]) for n in names])
                except (TypeError, ValueError):
                    continue
                lo = np.concatenate([leg.lower for leg in legs])
                hi = np.concatenate([leg.upper for leg in legs])
                if np.all(joints >= lo - 1e-9) and np.all(joints <= hi + 1e-9):
                    return joints
    return None


# ----------------------------------------------------------------------- collision geometry
def _local_corners(shape: Any) -> np.ndarray:
    shape.computeLocalAABB()
    lo, hi = np.asarray(shape.aabb_local.min_), np.asarray(shape.aabb_local.max_)
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )


def _support_points(geometry: pin.GeometryModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points (in each shape's frame) whose lowest one, less a radius, is the shape's lowest
    point in any pose: (points (P, 3), owning shape (P,), radius (P,))."""
    pts, owner, rad = [], [], []
    ring = np.linspace(0, 2 * math.pi, 24, endpoint=False)
    for g, go in enumerate(geometry.geometryObjects):
        s = go.geometry
        if isinstance(s, coal.Sphere):
            p, r = np.zeros((1, 3)), s.radius
        elif isinstance(s, coal.Capsule):
            p, r = np.array([[0, 0, -s.halfLength], [0, 0, s.halfLength]]), s.radius
        elif isinstance(s, coal.Cylinder):
            circle = np.c_[s.radius * np.cos(ring), s.radius * np.sin(ring)]
            p = np.concatenate(
                [np.c_[circle, np.full(24, z)] for z in (-s.halfLength, s.halfLength)]
            )
            r = 0.0
        elif isinstance(s, coal.ConvexBase):
            p, r = np.asarray(s.points(), dtype=float).reshape(-1, 3), 0.0
        else:  # boxes: the corners are exact; anything else: its bounding box
            p, r = _local_corners(s), 0.0
        pts.append(p)
        owner.append(np.full(len(p), g))
        rad.append(np.full(len(p), r))
    return np.concatenate(pts), np.concatenate(owner), np.concatenate(rad)


def _convex(shape: Any) -> Any:
    """A mesh shape as its convex hull (fast GJK against the scene), else its bounding box."""
    try:
        pts = np.asarray(shape.vertices(), dtype=float)
        hull = ConvexHull(pts)
    except (QhullError, ValueError, AttributeError):
        c = _local_corners(shape)
        lo, hi = c.min(axis=0), c.max(axis=0)
        return coal.Box(*np.maximum(hi - lo, 1e-4)), (lo + hi) / 2
    keep = hull.vertices
    remap = np.full(len(pts), -1, dtype=np.int64)
    remap[keep] = np.arange(len(keep))
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(hull.simplices), len(keep))
    bvh.addVertices(pts[keep])
    bvh.addTriangles(remap[hull.simplices])
    bvh.endModel()
    bvh.buildConvexRepresentation(False)
    return bvh.convex, None


def _collision_geometry(
    model: pin.Model, path: Path, legs: tuple[Leg, ...]
) -> tuple[pin.GeometryModel, tuple[str, ...], np.ndarray, np.ndarray]:
    """The URDF's collision shapes, meshes replaced by convex hulls, sensor dots dropped.

    Returns (geometry model, link name per shape, leg index per shape (-1 trunk), is-foot)."""
    dirs = [str(package_share_dir())] + [str(p) for p in path.parents][:4]
    try:
        raw = pin.buildGeomFromUrdf(model, str(path), pin.COLLISION, package_dirs=dirs)
    except Exception as exc:
        raise RobotError(f"{path}: cannot load collision geometry: {exc}") from exc
    joint_leg = {j: i for i, leg in enumerate(legs) for j in leg.joint_ids}
    foot_frames = {leg.foot_frame: i for i, leg in enumerate(legs)}
    out = pin.GeometryModel()
    links: list[str] = []
    leg_of: list[int] = []
    is_foot: list[bool] = []
    for go in raw.geometryObjects:
        shape = go.geometry
        placement = pin.SE3(go.placement)
        if isinstance(shape, coal.BVHModelBase):
            shape, centre = _convex(shape)
            if centre is not None:
                placement = placement * pin.SE3(np.eye(3), centre)
        c = _local_corners(shape)
        if np.max(c.max(axis=0) - c.min(axis=0)) < _TINY:
            continue
        leg = joint_leg.get(go.parentJoint, -1)
        foot = go.parentFrame in foot_frames
        if not foot and leg >= 0 and go.parentJoint == legs[leg].joint_ids[2]:
            # A sphere around the foot point on the last link is the foot too.
            if isinstance(shape, coal.Sphere):
                d = np.linalg.norm(placement.translation - legs[leg].foot_offset)
                foot = d <= shape.radius + 0.01
        obj = pin.GeometryObject(go.name, go.parentJoint, go.parentFrame, placement, shape)
        out.addGeometryObject(obj)
        links.append(model.frames[go.parentFrame].name)
        leg_of.append(leg)
        is_foot.append(foot)
    if not out.ngeoms:
        raise RobotError(f"{path}: the URDF has no collision geometry")
    return out, tuple(links), np.array(leg_of), np.array(is_foot, dtype=bool)


# ----------------------------------------------------------------------------- loading
_CACHE: dict[Path, Quadruped] = {}
_CACHE_LOCK = threading.Lock()


def load_robot(name_or_path: str | os.PathLike[str]) -> Quadruped:
    """A built-in robot by name (see `list_robots`) or any quadruped URDF file, built once per
    resolved path and shared afterwards (it is never mutated)."""
    text = os.fspath(name_or_path)
    if isinstance(name_or_path, str) and text in _ROBOTS:
        path, name = urdf_path(text), text
    else:
        path = Path(text).expanduser()
        if not path.is_file():
            known = ", ".join(_ROBOTS)
            raise RobotError(f"no robot {text!r}: not a built-in name ({known}) nor a URDF file")
        name = next((n for n in _ROBOTS if urdf_path(n) == path.resolve()), path.stem)
    path = path.resolve()
    with _CACHE_LOCK:
        robot = _CACHE.get(path)
        if robot is None:
            robot = _CACHE[path] = Quadruped(path, name)
        return robot
