"""Physics replay of a plan in MuJoCo (the optional `sim` extra): the planner's robot (its
URDF's masses, inertias and collision shapes, a free trunk) in the scene (primitives as
primitives, non-convex meshes split into boxes), the timed joint trajectory tracked by joint
servos clipped to the URDF's efforts, and a report of how the walk went. No UI imports.
docs/simulate.md says what the model is and what a replay does not prove."""

from ._model import FRICTION as FRICTION
from ._model import SimModel as SimModel
from ._model import build_model as build_model
from ._model import require_mujoco as require_mujoco
from ._replay import FALL_TILT_DEG as FALL_TILT_DEG
from ._replay import GOAL_TOLERANCE_M as GOAL_TOLERANCE_M
from ._replay import TIME_SCALE as TIME_SCALE
from ._replay import SimReport as SimReport
from ._replay import simulate as simulate
from ._replay import simulate_document as simulate_document
from ._replay import simulate_plan as simulate_plan

__all__ = [
    "FALL_TILT_DEG",
    "FRICTION",
    "GOAL_TOLERANCE_M",
    "SimModel",
    "SimReport",
    "TIME_SCALE",
    "build_model",
    "require_mujoco",
    "simulate",
    "simulate_document",
    "simulate_plan",
]
