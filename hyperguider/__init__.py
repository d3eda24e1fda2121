"""HyperGuider: human-in-the-loop path planning for quadruped robots.

The public names are defined once here; the implementation lives in the subpackages
(`scene`, `mapping`, `robot`, `planning`, `session`, `app`).
"""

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
from .planning import GridPath as GridPath
from .planning import LocalPlannerParams as LocalPlannerParams
from .planning import grid_astar as grid_astar
from .pose import Pose as Pose
from .robot import list_robots as list_robots
from .robot import load_robot as load_robot
from .scene import list_scenes as list_scenes
from .scene import load_scene as load_scene
from .session import Session as Session

__version__ = "0.1.0"
