"""Legs and feet found from a URDF's kinematic tree, by structure, never by joint names.

Every subtree off the root joint must be a serial chain of three revolute joints; the foot is
the link frame on the last joint farthest from it; legs are named from the hips' positions."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from hyperguider.errors import RobotError

_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_UNIT_AXES = {
    "JointModelRX": (1.0, 0.0, 0.0),
    "JointModelRY": (0.0, 1.0, 0.0),
    "JointModelRZ": (0.0, 0.0, 1.0),
}
LEG_NAMES = ("FL", "FR", "RL", "RR")
"""Leg order everywhere (front-left, front-right, rear-left, rear-right)."""


def frozen(a: Any) -> np.ndarray:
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
    """(3,) the foot point in the last joint's frame: the foot frame's origin, or the centre
    of a round foot that is not centred on it (`ball_feet`)."""
    reach: float
    """Upper bound on the hip-to-foot distance (sum of link offsets)."""
    ball_shift: np.ndarray = field(default_factory=lambda: frozen(np.zeros(3)))
    """(3,) the foot point in the foot frame: zero, or a round foot's centre (`ball_feet`)."""


def _joint_axis(joint: Any) -> np.ndarray:
    short = joint.shortname()
    if short in _UNIT_AXES:
        return np.array(_UNIT_AXES[short])
    axis = np.asarray(joint.extract().axis, dtype=float)
    return axis / np.linalg.norm(axis)


def find_legs(model: pin.Model, path: Path) -> tuple[Leg, Leg, Leg, Leg]:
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
                lower=frozen(lower),
                upper=frozen(upper),
                hip_in_trunk=frozen(placements[0, :3, 3]),
                placements=frozen(placements),
                axes=frozen(np.stack([_joint_axis(model.joints[j]) for j in chain])),
                foot_offset=frozen(foot),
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


BALL_SHIFT_MIN = 1e-3
"""A round foot whose centre lies farther than this (m) from its foot frame gets its centre as
the foot point (`ball_feet`)."""


def ball_feet(
    model: pin.Model, legs: tuple[Leg, ...], geometry: pin.GeometryModel, element: np.ndarray
) -> tuple[Leg, ...]:
    """`legs`, each leg whose contact element is a single sphere off its foot frame (ANYmal's
    sits 2.3 cm above it, along the shank) with that sphere's centre as its foot point.

    Why: the planner plants the foot point and puts it `sole_offset` above the ground. A ball
    rests on the ground below its centre however the shank tilts, but a point off the centre
    swings with the shank: planted, the sphere rolled up to 9 mm into the tread as the trunk
    moved over it (issue 20), and the crawl's stance sole-depth rule then stopped the ANYmals
    short of the goal. Other feet are returned as they are."""
    out = []
    for leg in legs:
        mine = [
            go
            for g, go in enumerate(geometry.geometryObjects)
            if element[g] and go.parentJoint == leg.joint_ids[2]
        ]
        centre = mine[0].placement.translation if len(mine) == 1 else None
        if (
            centre is None
            or not isinstance(mine[0].geometry, coal.Sphere)
            or np.linalg.norm(centre - leg.foot_offset) <= BALL_SHIFT_MIN
        ):
            out.append(leg)
            continue
        frame = model.frames[leg.foot_frame].placement
        shift = frame.rotation.T @ (centre - frame.translation)
        reach = leg.reach - float(np.linalg.norm(leg.foot_offset)) + float(np.linalg.norm(centre))
        out.append(replace(leg, foot_offset=frozen(centre), ball_shift=frozen(shift), reach=reach))
    return tuple(out)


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


def trunk_frame(model: pin.Model) -> int:
    for fid, f in enumerate(model.frames):
        if f.parentJoint == 1 and f.type == pin.FrameType.BODY:
            return fid
    return int(model.getFrameId(model.names[1]))
