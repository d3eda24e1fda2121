"""The simulated robot as MJCF, written from the planner's own loaded robot: pinocchio's
kinematic tree (joint placements and axes, the URDF's masses and inertias with fixed links
merged in, joint limits) and the coal collision shapes the planner checks. MuJoCo's own URDF
reader refuses several of the built-in robots (dummy links without inertia, .dae meshes);
the parsed model loads them all and is the same robot the planner planned for."""

from __future__ import annotations

import math
from dataclasses import dataclass
from xml.etree import ElementTree as ET

import coal
import numpy as np
import pinocchio as pin

from ..errors import SimulationError

ROBOT_GROUP = 1
"""contype of the robot's geoms; the scene's conaffinity. Robot pairs never collide (no
self-collision: the planner does not check it yet either), the robot and the scene do."""
ROBOT_RGBA = "0.25 0.35 0.6 1"
HOLD_ERROR_RAD = 0.01
"""The joint PD's stiffness: the error at which it gives the torque that holds a quarter of
the robot's weight at its standing height. Stiffer is not better with four feet down: the
legs' references are consistent with the planned footholds, not with where the feet landed,
and the mismatch becomes internal forces that a stiff servo makes large. On go1's crawl
(stairs10) 0.005 rad (1 760 N·m/rad) made the feet chatter (1 565 contact segments, 2.26 m of
summed stance slip) and the heading drift 7.9°; 0.01 rad gave 565 segments, 1.73 m and 3.2°,
and the walk went on 63 states further; a1's crawl arrived at 0.01 rad and ended 0.30 m off at
0.005. At 0.02 rad go1 tipped over at state 224 (docs/simulate.md)."""
DAMPING_TIME_S = 0.02
"""kv = kp · this: the servo's velocity gain as a time constant."""


@dataclass(frozen=True)
class RobotMjcf:
    """The robot's MJCF pieces and the names the replay looks up."""

    body: ET.Element
    """The trunk <body> with the whole tree under it (free joint included)."""
    actuators: list[ET.Element]
    """One <position> actuator per leg joint, in the planner's joint order."""
    joint_names: list[str]
    """MJCF names of the 12 leg joints in the planner's order."""
    foot_sites: list[str]
    """Per leg the site at the foot point."""
    geom_names: list[str]
    """MJCF name of each of the robot's collision shapes, in `robot.geometry` order."""
    ball_sites: list[tuple[str, float]]
    """Per leg (site at the foot's contact ball centre, radius): last-link contacts inside it
    are the foot standing, as in the planner."""
    gains: tuple[float, float]
    """(kp, kv) of every joint servo."""


def _fmt(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.asarray(values, dtype=float).reshape(-1))


def _quat(rotation: np.ndarray) -> str:
    q = pin.Quaternion(np.asarray(rotation, dtype=float))
    return _fmt([q.w, q.x, q.y, q.z])


def _axis(joint) -> np.ndarray:
    """The hinge axis of a pinocchio revolute joint, in its own frame."""
    short = joint.shortname()
    if short in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return np.eye(3)["XYZ".index(short[-1])]
    if short == "JointModelRevoluteUnaligned":
        return np.asarray(joint.extract().axis, dtype=float)
    raise SimulationError(f"joint type {short} is not simulated (only bounded revolute joints)")


def _geom(go, name: str, assets: ET.Element) -> ET.Element:
    """A MuJoCo geom for one coal shape, placed in its joint's frame."""
    shape = go.geometry
    attrs = {
        "name": name,
        "pos": _fmt(go.placement.translation),
        "quat": _quat(go.placement.rotation),
    }
    if isinstance(shape, coal.Box):
        attrs.update(type="box", size=_fmt(shape.halfSide))
    elif isinstance(shape, coal.Sphere):
        attrs.update(type="sphere", size=_fmt([shape.radius]))
    elif isinstance(shape, coal.Cylinder):
        attrs.update(type="cylinder", size=_fmt([shape.radius, shape.halfLength]))
    elif isinstance(shape, coal.Capsule):
        attrs.update(type="capsule", size=_fmt([shape.radius, shape.halfLength]))
    elif isinstance(shape, coal.ConvexBase):
        pts = np.asarray(shape.points(), dtype=float).reshape(-1, 3)
        ET.SubElement(assets, "mesh", name=f"{name}_hull", vertex=_fmt(pts))
        attrs.update(type="mesh", mesh=f"{name}_hull")
    else:
        raise SimulationError(
            f"collision shape {type(shape).__name__} of {go.name} is not simulated"
        )
    return ET.Element("geom", attrs)


def robot_mjcf(robot, assets: ET.Element) -> RobotMjcf:
    """The robot's MJCF body tree and actuators (meshes go into `assets`)."""
    model: pin.Model = robot.model
    if model.joints[1].shortname() != "JointModelFreeFlyer":
        raise SimulationError(f"{robot.name}: the model's root joint is not a free flyer")
    bodies: dict[int, ET.Element] = {}
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        if j == 1:
            body = ET.Element("body", name=model.names[j], pos="0 0 0")
            ET.SubElement(body, "freejoint", name="trunk_free")
        else:
            place = model.jointPlacements[j]
            body = ET.SubElement(
                bodies[model.parents[j]],
                "body",
                name=model.names[j],
                pos=_fmt(place.translation),
                quat=_quat(place.rotation),
            )
            qi = model.joints[j].idx_q
            ET.SubElement(
                body,
                "joint",
                name=model.names[j],
                type="hinge",
                axis=_fmt(_axis(model.joints[j])),
                range=_fmt([model.lowerPositionLimit[qi], model.upperPositionLimit[qi]]),
                limited="true",
            )
        I = np.asarray(inertia.inertia, dtype=float)  # noqa: E741 - the inertia tensor
        ET.SubElement(
            body,
            "inertial",
            pos=_fmt(inertia.lever),
            mass=f"{max(float(inertia.mass), 1e-4):.9g}",
            fullinertia=_fmt([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]),
        )
        bodies[j] = body
    geom_names = []
    for g, go in enumerate(robot.geometry.geometryObjects):
        name = f"g{g}_{go.name}"
        el = _geom(go, name, assets)
        el.set("contype", str(ROBOT_GROUP))
        el.set("conaffinity", "0")
        el.set("rgba", ROBOT_RGBA)
        bodies[go.parentJoint].append(el)
        geom_names.append(name)
    foot_sites, ball_sites = [], []
    for i, leg in enumerate(robot.legs):
        last = bodies[leg.joint_ids[-1]]
        ET.SubElement(last, "site", name=f"foot_{leg.name}", pos=_fmt(leg.foot_offset))
        ball = robot.foot_balls[i]
        ET.SubElement(last, "site", name=f"ball_{leg.name}", pos=_fmt(ball[:3]))
        foot_sites.append(f"foot_{leg.name}")
        ball_sites.append((f"ball_{leg.name}", float(ball[3])))
    kp, kv = _gains(robot)
    effort = np.asarray(model.effortLimit, dtype=float)
    joint_names, actuators = [], []
    for leg in robot.legs:
        for jid, vi in zip(leg.joint_ids, leg.v_index, strict=True):
            name = model.names[jid]
            e = float(effort[vi]) if effort[vi] > 0 else math.inf
            act = ET.Element("position", name=f"servo_{name}", joint=name, kp=f"{kp:.9g}")
            act.set("kv", f"{kv:.9g}")
            if math.isfinite(e):
                act.set("forcelimited", "true")
                act.set("forcerange", _fmt([-e, e]))
            actuators.append(act)
            joint_names.append(name)
    return RobotMjcf(
        bodies[1], actuators, joint_names, foot_sites, geom_names, ball_sites, (kp, kv)
    )


def _gains(robot) -> tuple[float, float]:
    """(kp, kv): a quarter of the weight held at standing height with HOLD_ERROR_RAD of error."""
    mass = float(sum(i.mass for i in robot.model.inertias))
    kp = mass * 9.81 * float(robot.standing_height) / 4.0 / HOLD_ERROR_RAD
    return kp, kp * DAMPING_TIME_S
