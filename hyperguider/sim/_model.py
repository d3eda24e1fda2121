"""One MuJoCo model of a robot in a scene: the robot's MJCF (`_robot_mjcf`), the scene's
geoms (`_scene_mjcf`), friction 0.8 on every contact, gravity, and the lookup tables the
replay needs (joint addresses, which robot geom is which shape)."""

from __future__ import annotations

import ctypes.util
import os
import sys
from dataclasses import dataclass
from xml.etree import ElementTree as ET

import numpy as np

from ..errors import SimulationError
from ._robot_mjcf import robot_mjcf
from ._scene_mjcf import scene_geoms

FRICTION = 0.8
"""Sliding friction of every geom (MuJoCo takes the larger of a pair's: 0.8 everywhere)."""
TIMESTEP = 0.001
"""Seconds per physics step (implicitfast integration, the servos' damping implicit)."""


SOLREF = "0.005 1"
"""The contacts' solref: a 5 ms time constant, critically damped (MuJoCo's default is 20 ms).
With the default, go1's feet crept back under load on the stairs until a foot landed 7 cm
short and a calf hit a riser; at 5 ms the same 240 states end 1.5 cm off (docs/simulate.md).
Five physics steps per time constant keep it stable."""
OPTIONS = {
    "timestep": f"{TIMESTEP:g}",
    "integrator": "implicitfast",
    "gravity": "0 0 -9.81",
    "cone": "elliptic",
    "impratio": "10",
    "noslip_iterations": "10",
}
"""MuJoCo's <option>: elliptic friction cones with a friction impedance ratio of 10, and the
noslip solver. MuJoCo's contacts are soft, and a foot held by friction creeps: go1 standing
still slid back 16 cm in 10 s with the default pyramidal cone, 7 mm with the elliptic one,
and 0 with the noslip solver on top (docs/simulate.md)."""


def require_mujoco():
    """The `mujoco` module, or a one-line SimulationError naming the extra. Without a display
    MuJoCo's offscreen renderer needs EGL: chosen here (MuJoCo reads MUJOCO_GL once, at
    import) when the library exists and the user has not picked one."""
    if "mujoco" not in sys.modules and not os.environ.get("MUJOCO_GL"):
        if not os.environ.get("DISPLAY") and ctypes.util.find_library("EGL"):
            os.environ["MUJOCO_GL"] = "egl"
    try:
        import mujoco
    except ImportError:
        raise SimulationError(
            "physics replay needs the optional package 'mujoco': pip install 'hyperguider[sim]'"
        ) from None
    return mujoco


@dataclass(frozen=True, eq=False)
class SimModel:
    """A compiled MuJoCo model and what the replay looks up in it."""

    model: object
    """mujoco.MjModel."""
    xml: str
    """The MJCF it was compiled from."""
    joint_qpos: np.ndarray
    """(12,) qpos addresses of the leg joints in the planner's order."""
    joint_dof: np.ndarray
    """(12,) dof addresses of the same joints."""
    trunk_body: int
    foot_sites: np.ndarray
    """(4,) site ids of the foot points."""
    ball_sites: np.ndarray
    """(4,) site ids of the foot contact balls' centres."""
    ball_radius: np.ndarray
    """(4,) their radii."""
    geom_shape: np.ndarray
    """(ngeom,) index into robot.geometry for robot geoms, -1 for the scene's."""
    robot_leg: np.ndarray
    """(G,) per robot shape its leg, -1 for the trunk (robot.geometry_leg)."""
    robot_is_foot: np.ndarray
    """(G,) the shape is a foot's contact element (robot.geometry_is_foot)."""
    robot_last_link: np.ndarray
    """(G,) the shape moves with its leg's last joint (robot.geometry_on_last_link)."""
    shape_names: tuple[str, ...]
    gains: tuple[float, float]
    scene_parts: dict
    """Scene mesh name → how it went in ('box', 'convex mesh', 'N boxes')."""


def build_model(robot, scene, *, pitch: float | None = None, obstacles=()) -> SimModel:
    """The robot (free trunk, PD servos clipped to the URDF's efforts) standing in the scene.
    `pitch` is the column size that splits non-convex scene meshes (default: half the
    scene's voxel size); `obstacles` are virtual boxes as (centre, size, yaw)."""
    mujoco = require_mujoco()
    root = ET.Element("mujoco", model=f"{robot.name}_in_{scene.name}")
    ET.SubElement(
        root,
        "compiler",
        angle="radian",
        boundmass="1e-4",
        boundinertia="1e-8",
        balanceinertia="true",
    )
    ET.SubElement(root, "option", dict(OPTIONS))
    default = ET.SubElement(root, "default")
    geom_default = {"friction": f"{FRICTION:g} 0.005 0.0001", "condim": "3"}
    if SOLREF:
        geom_default["solref"] = SOLREF
    ET.SubElement(default, "geom", geom_default)
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "global", offwidth="1280", offheight="720")
    assets = ET.SubElement(root, "asset")
    ET.SubElement(
        assets,
        "texture",
        name="sky",
        type="skybox",
        builtin="gradient",
        rgb1="0.6 0.7 0.8",
        rgb2="0.2 0.25 0.3",
        width="64",
        height="64",
    )
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", pos="0 0 6", dir="0 0 -1", directional="true")
    step = float(scene.voxel_size) / 2 if pitch is None else float(pitch)
    geoms, meshes, how = scene_geoms(scene, step, obstacles)
    assets.extend(meshes)
    for g in geoms:
        g.set("rgba", "0.65 0.65 0.62 1")
    world.extend(geoms)
    rob = robot_mjcf(robot, assets)
    world.append(rob.body)
    actuator = ET.SubElement(root, "actuator")
    actuator.extend(rob.actuators)
    xml = ET.tostring(root, encoding="unicode")
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else repr(exc)
        raise SimulationError(f"MuJoCo refused the model of {robot.name}: {first}") from None
    jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in rob.joint_names]
    shape = np.full(model.ngeom, -1, dtype=int)
    for g, name in enumerate(rob.geom_names):
        shape[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)] = g
    site = lambda n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n)  # noqa: E731
    return SimModel(
        model=model,
        xml=xml,
        joint_qpos=np.array([model.jnt_qposadr[j] for j in jid], dtype=int),
        joint_dof=np.array([model.jnt_dofadr[j] for j in jid], dtype=int),
        trunk_body=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, rob.body.get("name")),
        foot_sites=np.array([site(n) for n in rob.foot_sites], dtype=int),
        ball_sites=np.array([site(n) for n, _ in rob.ball_sites], dtype=int),
        ball_radius=np.array([r for _, r in rob.ball_sites], dtype=float),
        geom_shape=shape,
        robot_leg=np.asarray(robot.geometry_leg, dtype=int),
        robot_is_foot=np.asarray(robot.geometry_is_foot, dtype=bool),
        robot_last_link=np.asarray(robot.geometry_on_last_link, dtype=bool),
        shape_names=tuple(go.name for go in robot.geometry.geometryObjects),
        gains=rob.gains,
        scene_parts=how,
    )
