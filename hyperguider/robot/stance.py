"""The stance a robot is planned around: its footprint, the trunk-height band its legs allow
over flat ground, and the highest step a foot can be lifted onto.

Functions of a `Quadruped` under construction (they read its legs, IK and geometry)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from hyperguider.errors import RobotError
from hyperguider.robot.legs import Leg

if TYPE_CHECKING:
    from hyperguider.robot._model import Quadruped


def translation(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def scan_band(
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
            q = robot.configuration(translation(0, 0, h), joints)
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


def max_step(robot: Quadruped, h: float) -> float:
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


def srdf_standing(path: Path, model: pin.Model, legs: tuple[Leg, ...]) -> np.ndarray | None:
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
