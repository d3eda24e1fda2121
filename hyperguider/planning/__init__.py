"""Planning: the global grid A* (paper IV.A), the local planner (IV.B) and the learning loop."""

from hyperguider.planning.global_planner import GlobalPlan as GlobalPlan
from hyperguider.planning.global_planner import GlobalPlanner as GlobalPlanner
from hyperguider.planning.grid_astar import GridPath as GridPath
from hyperguider.planning.grid_astar import grid_astar as grid_astar
from hyperguider.planning.learning import IterationStats as IterationStats
from hyperguider.planning.learning import LearningResult as LearningResult
from hyperguider.planning.learning import learn as learn
from hyperguider.planning.local_planner import LocalPlanner as LocalPlanner
from hyperguider.planning.local_planner import LocalPlannerParams as LocalPlannerParams
from hyperguider.planning.local_planner import LocalResult as LocalResult
from hyperguider.planning.local_planner import RobotState as RobotState
from hyperguider.planning.passability import BodyNeeds as BodyNeeds
from hyperguider.planning.passability import Passage as Passage
from hyperguider.planning.passability import narrowest_passages as narrowest_passages
from hyperguider.planning.separation import Separation as Separation
from hyperguider.planning.separation import separation as separation
from hyperguider.planning.world import PlanningWorld as PlanningWorld
from hyperguider.planning.world import WorldData as WorldData
from hyperguider.planning.world_model import WorldModel as WorldModel
