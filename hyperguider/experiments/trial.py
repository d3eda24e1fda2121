"""One trial: a learning run on one scene, robot and set of virtual boxes, as a pure function of
its spec (plain data in, plain data out), so that any executor — a local process pool, a Ray
cluster — can run it and the same spec gives the same figures, timings aside.

A trial never shares mutable state with another: each gets a fresh Session (fresh weights);
only the loaded scene and robot, which are never mutated, are cached per process to save the
seconds their loading costs.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

Box = tuple[float, float, float, float, float, float, float]
"""A virtual obstacle as cx, cy, cz, sx, sy, sz (metres), yaw (radians)."""

TIMING_KEYS = frozenset({"time_s", "total_time_s", "setup_s", "wall_s", "mean_iteration_time_s"})
"""Result keys that measure time: the only figures allowed to differ between two runs."""


@dataclass(frozen=True)
class TrialSpec:
    """Everything a trial depends on. Two equal specs give equal results, timings aside."""

    name: str
    """Label in reports ("autonomous", "operator-07", "stairs10/go1/0.05")."""
    scene: str
    """Built-in scene name or a scene file path (which must exist where the trial runs)."""
    robot: str | None = None
    """Robot name or URDF path; None: the scene's."""
    voxel_size: float | None = None
    """Metres; None: the scene's."""
    boxes: tuple[Box, ...] = ()
    """Virtual obstacles placed before iteration 1."""
    max_iterations: int = 10
    seed: int = 0
    """The seed the boxes were drawn with (recorded; the planner itself is deterministic)."""
    params: dict = field(default_factory=dict)
    """Overrides of LocalPlannerParams by field name (e.g. {"max_requests": 100})."""
    group: str = "run"
    """What the trial stands for in its study ("autonomous", "guided", "cell")."""
    extra: dict = field(default_factory=dict)
    """Plain data carried through to the result (e.g. which clusters boxes were drawn near)."""

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["boxes"] = [list(b) for b in self.boxes]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> TrialSpec:
        d = dict(d)
        d["boxes"] = tuple(tuple(float(v) for v in b) for b in d.get("boxes", ()))
        return cls(**d)

    @property
    def id(self) -> str:
        """Stable id: a hash of the spec, so that --resume recognises a finished trial."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@functools.lru_cache(maxsize=8)
def _loaded(scene: str, robot: str | None):
    from ..robot import load_robot
    from ..scene import load_scene

    sc = load_scene(scene)
    return sc, load_robot(robot or sc.robot)


def file_sha256(path: str | Path | None) -> str | None:
    """Hex digest of a file's bytes (scene or URDF), None without a file."""
    if path is None or not Path(path).is_file():
        return None
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def planner_params(overrides: dict):
    """The planner's parameters with `overrides`, and without the wall-clock budget per
    iteration: a budget in seconds would make the figures depend on the machine's load. The
    trial's own timeout (the executor's) bounds the run instead."""
    from ..planning import LocalPlannerParams

    names = {f.name for f in dataclasses.fields(LocalPlannerParams)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(
            f"unknown planner parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}"
        )
    fixed = {"time_budget_s": None} if "time_budget_s" in names else {}
    return dataclasses.replace(LocalPlannerParams(), **{**fixed, **overrides})


def _weights_doc(weights, spec) -> dict:
    keys, values = weights.to_arrays()
    keys = np.asarray(keys, dtype=np.int64)
    doc = {"keys": keys.tolist(), "values": [float(v) for v in values]}
    if keys.ndim == 2 and keys.shape[1] >= 3 and len(keys):
        doc["xyz"] = np.round(spec.index_to_world(keys[:, :3]), 6).tolist()
    return doc


def run_trial(spec_dict: dict) -> dict:
    """Run one trial and return its figures as plain data (JSON-ready).

    Planning outcomes (goal not reached, no path because a box blocks the way) are results;
    anything else raised is a crash, which the executor records as a failed trial."""
    from .. import __version__
    from ..errors import InvalidPoseError, NoPathError
    from ..session import IterationFinished, Session

    spec = TrialSpec.from_dict(spec_dict)
    t0 = time.perf_counter()
    scene, robot = _loaded(spec.scene, spec.robot)
    per_iteration: list[dict] = []
    out: dict = {
        "id": spec.id,
        "spec": spec.to_dict(),
        "versions": {
            "hyperguider": __version__,
            "python": platform.python_version(),
            "scene": scene.name,
            "scene_sha256": file_sha256(scene.path),
            "robot": robot.name,
            "robot_urdf_sha256": file_sha256(getattr(robot, "urdf_path", None)),
            "seed": spec.seed,
        },
        "outcome": "ok",
        "error": "",
    }
    with Session(
        scene,
        spec.robot or scene.robot,
        voxel_size=spec.voxel_size,
        params=planner_params(spec.params),
        autoplan=False,
    ) as session:
        out["setup_s"] = time.perf_counter() - t0
        out["voxel_size"] = session.model.spec.voxel_size
        out["standing_height"] = float(robot.standing_height)
        out["start"] = [float(v) for v in session.state.start.xyz]
        out["goal"] = [float(v) for v in session.state.goal.xyz]

        def on_event(ev) -> None:
            # Runs on the planner thread right after the iteration's weights are published.
            if isinstance(ev, IterationFinished):
                pos, act = session.position_weights, session.action_weights
                per_iteration.append(
                    {"position_mass": float(pos.total()), "action_mass": float(act.total())}
                )

        session.subscribe(on_event)
        for b in spec.boxes:
            session.add_obstacle(b[:3], b[3:6], b[6])
        result = None
        try:
            result = session.learn(spec.max_iterations)
        except (NoPathError, InvalidPoseError) as exc:
            out["outcome"] = "no_path"
            out["error"] = f"{type(exc).__name__}: {exc}"
        iterations = [it.to_dict() for it in (result.iterations if result else [])]
        for row, extra in zip(iterations, per_iteration, strict=False):
            row.update(extra)
        last = iterations[-1] if iterations else None
        reached = bool(last and last["reached_goal"])
        if last is not None and not reached:
            out["outcome"] = "not_reached"
            out["error"] = last.get("partial_reason", "")
        out.update(
            converged=bool(result and result.converged),
            reached=reached,
            iterations=iterations,
            n_iterations=len(iterations),
            total_time_s=float(result.total_time_s) if result else 0.0,
            mean_iteration_time_s=(
                float(result.total_time_s) / len(iterations) if iterations else 0.0
            ),
            requests=int(sum(r["requests"] for r in iterations)),
            final_states=int(last["path_states"]) if last else 0,
            final_length_m=float(last.get("path_length_m", 0.0)) if last else 0.0,
            position_weights=int(last["position_weights"]) if last else 0,
            action_weights=int(last["action_weights"]) if last else 0,
            weights={
                "position": _weights_doc(session.position_weights, session.model.spec),
                "action": _weights_doc(session.action_weights, session.model.spec),
            },
        )
        out["learned_weights"] = out["position_weights"] + out["action_weights"]
    return out


def non_timing(doc):
    """`doc` without its timing figures (recursively): what two executors must agree on."""
    if isinstance(doc, dict):
        return {k: non_timing(v) for k, v in doc.items() if k not in TIMING_KEYS}
    if isinstance(doc, list):
        return [non_timing(v) for v in doc]
    return doc
