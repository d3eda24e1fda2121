"""What every export writes, as plain data: one consistent snapshot of a session's latest plan
(states, global path, obstacles, weights, learning metrics), plus the time axis that turns the
states into a timed walk (planning.timing's time law). The writers take a `PlanExport`, never
a Session."""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import ExportError
from ..mapping.obstacles import BoxObstacle
from ..planning.learning import IterationStats
from ..planning.local_planner import RobotState
from ..planning.timing import DEFAULT_SPEED as DEFAULT_SPEED
from ..planning.timing import MIN_STEP_S as MIN_STEP_S
from ..planning.timing import GaitTiming, state_times
from ..pose import Pose

FRAME = "map"
"""The world frame every export uses. A frame prefix never applies to it, so a prefixed plan
overlays the robot's own map."""

UNPREFIXED_TOPICS = ("/tf", "/tf_static")
"""Topics a prefix leaves alone: tf is one shared bus, where prefixed frame names keep the
plan's robot apart from the real one."""

_PREFIX = re.compile(r"[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*/?")


@dataclass(frozen=True)
class PlanExport:
    """A plan and its context, taken from one session snapshot."""

    scene: object
    """The `Scene` (its meshes are drawn as the environment)."""
    robot: object
    """The `Quadruped` (legs, joint names, URDF, pinocchio model)."""
    states: tuple[RobotState, ...]
    """The final local path, start to goal."""
    global_path: np.ndarray
    """(N, 3) world centres of the global plan's cells."""
    start: Pose
    goal: Pose
    waypoints: tuple[Pose, ...] = ()
    obstacles: tuple[tuple[int, BoxObstacle], ...] = ()
    """The virtual boxes as (id, box)."""
    weight_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    """(N, 3) world centres of the cells with a learned positional weight."""
    weight_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(N,) their weights (voxel units)."""
    iterations: tuple[IterationStats, ...] = ()
    """The learning run's rows of Table I."""
    stats: IterationStats | None = None
    """The row of the iteration that produced `states`."""
    voxel_size: float = 0.0
    edit_version: int = 0

    @property
    def trunk_frame(self) -> str:
        """Name of the robot's root link (the frame the trunk pose places)."""
        return self.robot.model.frames[self.robot.trunk_frame].name

    @property
    def joint_names(self) -> list[str]:
        """The 12 leg joints, legs in the robot's order, hip to knee."""
        return [name for leg in self.robot.legs for name in leg.joint_names]


def plan_export(session) -> PlanExport:
    """The session's latest completed plan as a PlanExport (ExportError when there is none)."""
    snap = session.snapshot()
    result = snap.result
    if result is None or not result.states:
        raise ExportError("no completed plan to export yet (plan or learn first)")
    spec = session.model.spec
    keys, values = snap.position_weights
    cells = result.global_cells()  # the whole followed path, not the last replan's piece
    return PlanExport(
        scene=session.scene,
        robot=session.robot,
        states=tuple(result.states),
        global_path=(
            spec.index_to_world(cells) if cells is not None and len(cells) else np.zeros((0, 3))
        ),
        start=snap.state.start,
        goal=snap.state.goal,
        waypoints=tuple(p for _, p in snap.state.waypoints),
        obstacles=tuple(snap.state.obstacles),
        weight_points=spec.index_to_world(keys) if len(keys) else np.zeros((0, 3)),
        weight_values=np.asarray(values, dtype=float),
        iterations=tuple(snap.history),
        stats=result.stats,
        voxel_size=float(spec.voxel_size),
        edit_version=int(result.version),
    )


def check_prefix(prefix: str | None) -> str:
    """A frame/topic prefix as given to --frame-prefix (`plan` or `plan/`), normalised to end
    in '/'; '' for none. Refuses names ROS would not accept as a namespace."""
    if not prefix:
        return ""
    if not isinstance(prefix, str) or not _PREFIX.fullmatch(prefix):
        raise ExportError(
            f"frame prefix {prefix!r} is not a ROS name: letters, digits and '_', parts "
            "separated by '/', each starting with a letter (e.g. 'plan/')"
        )
    return prefix if prefix.endswith("/") else prefix + "/"


def prefixed_frame(prefix: str, frame: str) -> str:
    """A robot frame's name under `prefix` (the world frame keeps its name)."""
    return frame if frame == FRAME else prefix + frame


def prefixed_topic(prefix: str, topic: str) -> str:
    """A topic's name under `prefix`: '/plan/global_path'; /tf and /tf_static stay."""
    return topic if topic in UNPREFIXED_TOPICS or not prefix else "/" + prefix + topic[1:]


def check_speed(speed: float) -> float:
    try:
        v = float(speed)
    except (TypeError, ValueError):
        raise ExportError(f"speed must be a number of m/s, got {speed!r}") from None
    if not (math.isfinite(v) and 0 < v <= 10):
        raise ExportError(f"speed must be between 0 and 10 m/s, got {speed}")
    return v


def time_axis(robot, states, speed: float = DEFAULT_SPEED) -> np.ndarray:
    """Seconds from the first state to each state by the time law (planning.timing), `speed`
    the upper bound on the trunk's speed."""
    return state_times(robot, states, GaitTiming(max_speed=check_speed(speed)))


def state_stamps(
    robot, states, speed: float = DEFAULT_SPEED, start_ns: int | None = None
) -> tuple[int, list[int], np.ndarray]:
    """(first timestamp, each state's timestamp in ns, seconds from the first state): the one
    place every timed export (bag, MCAP, live view) takes its per-state stamps from."""
    times = time_axis(robot, states, speed)
    t0 = start_time_ns(start_ns)
    return t0, [t0 + int(round(t * 1e9)) for t in times], times


def start_time_ns(start_ns: int | None = None) -> int:
    """The export's first timestamp: `start_ns`, else now rounded to the second (a recording
    would start at the wall clock; rounding keeps the numbers readable)."""
    if start_ns is not None:
        return int(start_ns)
    return (time.time_ns() // 1_000_000_000) * 1_000_000_000


def quat_xyzw(rotation: np.ndarray) -> np.ndarray:
    """(x, y, z, w) of a 3x3 rotation matrix (ROS and Foxglove order)."""
    return Rotation.from_matrix(np.asarray(rotation, dtype=float)).as_quat()


def yaw_quat_xyzw(yaw: float) -> np.ndarray:
    return np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])


def path_yaws(points: np.ndarray, first: float = 0.0) -> np.ndarray:
    """Heading of each point of a polyline along its next segment (the last keeps the previous
    heading; a vertical segment keeps the heading before it)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    yaws = np.full(len(pts), float(first))
    prev = float(first)
    for i in range(len(pts) - 1):
        d = pts[i + 1, :2] - pts[i, :2]
        if float(np.hypot(*d)) > 1e-9:
            prev = math.atan2(d[1], d[0])
        yaws[i] = prev
    if len(pts):
        yaws[-1] = prev
    return yaws


def require(module: str, what: str):
    """Import an optional package of the `export` extra, or raise a one-line ExportError."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise ExportError(
            f"{what} export needs the optional package {module.split('.')[0]!r}: "
            "pip install 'hyperguider[export]'"
        ) from None
