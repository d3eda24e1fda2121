"""A fingerprint of what the local planner computes, for refactors that must not change it:
nine planning runs (stairs10 with go1's paper gait and with the crawl, a box that forces
learning, back-ups and the paper's rules, the corridor shut to an impassable verdict, a
heading-aware global plan, a partial global plan, a waypoint, a max_states stop), every field
of every `LocalResult` (`time_s` left out) and every `LocalProgress` event, hashed per run.
Work is bounded by counts (no wall-clock budget), so two checkouts give equal hashes exactly
when they compute the same states.

    PYTHONPATH=$PWD python benchmarks/planner_fingerprint.py [--out FILE.pkl] [RUN ...]

Run it on the base commit and on the change; compare the printed hashes (or the pickles).
"""

from __future__ import annotations

import argparse
import dataclasses
import enum
import hashlib
import json
import pickle
from dataclasses import replace

import numpy as np

from hyperguider import LocalPlannerParams, Session
from hyperguider.planning import local_planner
from hyperguider.planning.local_types import gait_params
from hyperguider.session.events import LocalProgress

_SOLVED: list = []
_solve = local_planner.LocalPlanner.solve


def _recording_solve(self, *args, **kwargs):
    result = _solve(self, *args, **kwargs)
    _SOLVED.append(result)
    return result


def canon(x):
    """`x` as JSON-able data that keeps every bit (arrays as bytes, floats as hex)."""
    if isinstance(x, np.ndarray):
        return ["nd", str(x.dtype), list(x.shape), x.tobytes().hex()]
    if isinstance(x, enum.Enum):
        return ["enum", type(x).__name__, str(x.value)]
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        fields = dataclasses.fields(x)
        return [type(x).__name__, {f.name: canon(getattr(x, f.name)) for f in fields
                                   if f.name != "time_s"}]  # fmt: skip
    if isinstance(x, (list, tuple)):
        return [canon(v) for v in x]
    if isinstance(x, dict):
        return {str(k): canon(v) for k, v in x.items()}
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return ["f", float(x).hex()]
    if x is None or isinstance(x, str):
        return x
    raise TypeError(f"cannot fingerprint a {type(x).__name__}")


def _box(s: Session) -> None:
    s.add_obstacle(center=(1.35, 0.0, 0.6), size=(0.2, 0.2, 0.2))


def _closed(s: Session) -> None:
    s.add_obstacle((1.6, 1.125, 0.4), (1.0, 0.75, 0.8))  # tests/test_impassable.py's box
    s.set_goal((2.8, 0.0, 0.28))


def _heading(s: Session) -> None:
    s.world.heading_aware = True


def _waypoint(s: Session) -> None:
    _box(s)
    s.add_waypoint((0.6, 0.4, 0.6))


_P = LocalPlannerParams(time_budget_s=None)
RUNS = {
    "stairs10_paper": ("stairs10", 2, _P, None),
    "stairs10_crawl": ("stairs10", 1, replace(gait_params("crawl"), time_budget_s=None), None),
    "stairs10_box_learn": ("stairs10", 4, _P, _box),
    "stairs10_box_paper_rules": (
        "stairs10",
        1,
        replace(_P, paper_rules=True, max_requests=40),
        _box,
    ),
    "corridor_closed": ("corridor", 3, _P, _closed),
    "stairs10_heading": ("stairs10", 1, _P, _heading),
    "stairs10_partial": ("stairs10", 1, replace(_P, max_expansions=300), None),
    "stairs10_waypoint_box": ("stairs10", 3, _P, _waypoint),
    "stairs10_max_states": ("stairs10", 1, replace(_P, max_states=40), None),
}
"""name: (scene, learning iterations, params, setup)."""


def fingerprint(name: str) -> tuple[list, str]:
    """One run's canonical record and its hash; prints a line with its counts."""
    scene, iterations, params, setup = RUNS[name]
    _SOLVED.clear()
    progress: list[LocalProgress] = []
    with Session(scene, "go1", autoplan=False, params=params) as s:
        if setup is not None:
            setup(s)
        s.subscribe(lambda e: progress.append(e) if isinstance(e, LocalProgress) else None)
        s.learn(iterations)
    record = [canon(r) for r in _SOLVED] + [canon(progress)]
    digest = hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()
    states = sum(len(r.states) for r in _SOLVED)
    print(
        f"{name:26s} {digest[:16]}  {len(_SOLVED)} solves, {states} states, requests "
        f"{[r.requests for r in _SOLVED]}, {[str(r.stop_reason) for r in _SOLVED]}",
        flush=True,
    )
    return record, digest


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="*", help=f"default: all of {', '.join(RUNS)}")
    ap.add_argument("--out", help="pickle every run's canonical record here")
    args = ap.parse_args()
    unknown = [r for r in args.runs if r not in RUNS]
    if unknown:
        ap.error(f"unknown run(s) {', '.join(unknown)}; the runs are {', '.join(RUNS)}")
    local_planner.LocalPlanner.solve = _recording_solve
    records, digests = {}, []
    for name in args.runs or list(RUNS):
        records[name], digest = fingerprint(name)
        digests.append(digest)
    print("all", hashlib.sha256("".join(digests).encode()).hexdigest())
    if args.out:
        with open(args.out, "wb") as f:
            pickle.dump(records, f)


if __name__ == "__main__":
    main()
