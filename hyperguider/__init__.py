"""HyperGuider: human-in-the-loop path planning for quadruped robots.

The public names are defined once here; the implementation lives in the subpackages
(`scene`, `mapping`, `robot`, `planning`, `session`, `app`). They are imported on first use
(PEP 562), so `import hyperguider.errors` or the CLI's argument checks do not pay seconds for
numba, pinocchio and trimesh.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .errors import HyperGuiderError as HyperGuiderError
from .errors import InvalidPoseError as InvalidPoseError
from .errors import MapError as MapError
from .errors import NoPathError as NoPathError
from .errors import PlanningCancelled as PlanningCancelled
from .errors import PlanningError as PlanningError
from .errors import RobotError as RobotError
from .errors import SceneError as SceneError
from .errors import SessionError as SessionError
from .errors import StorageError as StorageError

if TYPE_CHECKING:
    from .planning import GridPath as GridPath
    from .planning import LocalPlannerParams as LocalPlannerParams
    from .planning import grid_astar as grid_astar
    from .pose import Pose as Pose
    from .robot import list_robots as list_robots
    from .robot import load_robot as load_robot
    from .scene import list_scenes as list_scenes
    from .scene import load_scene as load_scene
    from .session import Session as Session

_LAZY = {
    "GridPath": ".planning",
    "LocalPlannerParams": ".planning",
    "grid_astar": ".planning",
    "Pose": ".pose",
    "list_robots": ".robot",
    "load_robot": ".robot",
    "list_scenes": ".scene",
    "load_scene": ".scene",
    "Session": ".session",
}

__version__ = "0.1.0"

__all__ = [
    "HyperGuiderError",
    "InvalidPoseError",
    "MapError",
    "NoPathError",
    "PlanningCancelled",
    "PlanningError",
    "RobotError",
    "SceneError",
    "SessionError",
    "StorageError",
    *_LAZY,
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'hyperguider' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
