"""Quadruped robots: URDF → pinocchio model with legs and feet, leg IK, collision checks.

`load_robot(name)` builds a `Quadruped` once (cached); each thread makes its own
`RobotWorkspace` with `robot.workspace()` for IK, forward kinematics and collisions against a
`CollisionWorld` (scene triangles + virtual obstacle boxes): what a foot may touch is in
`sole`, which of its own shapes may not touch in `self_collision`."""

from hyperguider.robot._catalog import DEFAULT_ROBOT as DEFAULT_ROBOT
from hyperguider.robot._catalog import list_robots as list_robots
from hyperguider.robot._catalog import package_share_dir as package_share_dir
from hyperguider.robot._catalog import urdf_path as urdf_path
from hyperguider.robot._collision_world import CollisionWorld as CollisionWorld
from hyperguider.robot._model import Quadruped as Quadruped
from hyperguider.robot._workspace import Contact as Contact
from hyperguider.robot._workspace import RobotWorkspace as RobotWorkspace
from hyperguider.robot.legs import LEG_NAMES as LEG_NAMES
from hyperguider.robot.legs import Leg as Leg
from hyperguider.robot.loader import load_robot as load_robot
from hyperguider.robot.self_collision import SelfCollision as SelfCollision

__all__ = [
    "DEFAULT_ROBOT",
    "LEG_NAMES",
    "CollisionWorld",
    "Contact",
    "Leg",
    "Quadruped",
    "RobotWorkspace",
    "SelfCollision",
    "list_robots",
    "load_robot",
    "package_share_dir",
    "urdf_path",
]
