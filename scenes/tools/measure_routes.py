"""Measure the indoor built-ins: the free width of every door, and each named route planned
with a robot on the mesh scene and on its scan, bounded by iterations and a per-iteration
time budget (the numbers in docs/scenes.md).

    python scenes/tools/measure_routes.py --free-width
    python scenes/tools/measure_routes.py --scene apartment --robot go1 --iterations 5 --budget 10

Free width: the shortest distance (coal, between the meshes of the scene file) across the
frame between its two jambs and, with a leaf, between the leaf and the jamb it does not hang
from: the widest body that fits straight through the frame.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import coal
import numpy as np

TOOLS = Path(__file__).resolve().parent
sys.path.insert(0, str(TOOLS))
sys.path.insert(0, str(TOOLS.parents[1]))
from indoor_plans import PLANS  # noqa: E402

from hyperguider.planning.local_types import LocalPlannerParams  # noqa: E402
from hyperguider.scene import load_scene  # noqa: E402
from hyperguider.session import Session  # noqa: E402

SCENES = TOOLS.parent


def _bvh(mesh) -> coal.BVHModelOBBRSS:
    m = coal.BVHModelOBBRSS()
    m.beginModel(len(mesh.faces), len(mesh.vertices))
    m.addVertices(np.ascontiguousarray(mesh.vertices, dtype=float))
    m.addTriangles(np.ascontiguousarray(mesh.faces, dtype=np.int64))
    m.endModel()
    return m


def _distance(a, b) -> float:
    res = coal.DistanceResult()
    eye = coal.Transform3s()
    return float(coal.distance(_bvh(a), eye, _bvh(b), eye, coal.DistanceRequest(), res))


def free_widths(name: str) -> dict[str, float]:
    """Door name -> measured free width (m) in the scene file `name`.toml."""
    plan = PLANS[name]
    meshes = {m.name: m.mesh for m in load_scene(SCENES / f"{name}.toml").meshes}
    out = {}
    for w in plan.walls:
        axis = 0 if w.axis == "x" else 1
        segs = [m for k, m in meshes.items() if k.startswith(w.name + "-") and "-head-" not in k]
        for d in w.doors:
            lo = min(segs, key=lambda m: abs(m.bounds[1][axis] - d.lo))
            hi = min(segs, key=lambda m: abs(m.bounds[0][axis] - d.hi))
            width = _distance(lo, hi)
            if d.open_deg is not None:
                width = min(width, _distance(meshes[f"door-{d.name}"], hi if d.hinge_at_lo else lo))
            out[d.name] = round(width, 3)
    return out


def measure(scene: str, robot: str, iterations: int, budget: float, routes: list[str]) -> list:
    """Plan each route of `scene` (a plan name, or its -scan) with `robot`; one row a route."""
    plan = PLANS[scene.removesuffix("-scan")]
    t0 = time.perf_counter()
    params = LocalPlannerParams(time_budget_s=budget or None)
    rows = []
    with Session(SCENES / f"{scene}.toml", robot, autoplan=False, params=params) as s:
        setup = time.perf_counter() - t0
        for r in plan.routes:
            if routes and r.name not in routes:
                continue
            row = {"scene": scene, "robot": robot, "route": r.name, "setup_s": round(setup, 1)}
            try:
                s.reset_weights()
                s.set_start((*r.start, s.state.start.xyz[2]))
                s.set_goal((*r.goal, s.state.goal.xyz[2]))
                g = s.plan_global()
                row["global_cells"] = len(g.cells)
                res = s.learn(iterations)
                its = res.iterations
                row.update(
                    converged=res.converged,
                    iterations=len(its),
                    time_s=round(res.total_time_s, 1),
                    requests=[it.requests for it in its],
                    states=[it.path_states for it in its],
                    reached=[it.reached_goal for it in its],
                    why=its[-1].partial_reason if its else "",
                    stop=its[-1].stop_reason if its else "",
                    escalations=[it.escalations for it in its],
                )
                if res.impassable is not None:
                    v = res.impassable
                    row["verdict"] = dict(
                        at=[round(float(c), 2) for c in v.position], cause=v.cause,
                        measured=round(v.measured, 3), needed=round(v.needed, 3),
                    )  # fmt: skip
            except Exception as exc:  # a report row, not a crash: the next route still runs
                row["error"] = f"{type(exc).__name__}: {exc}"
            print(json.dumps(row), flush=True)
            rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--free-width", action="store_true", help="print the doors' free widths")
    ap.add_argument("--scene", default=None, help="apartment, office, apartment-scan, ...")
    ap.add_argument("--robot", default="go1")
    ap.add_argument("--iterations", type=int, default=5)
    ap.add_argument(
        "--budget",
        type=float,
        default=10.0,
        help="wall-clock s per iteration; 0: none (bounded by states and requests only)",
    )
    ap.add_argument("--route", action="append", default=[])
    args = ap.parse_args(argv)
    if args.free_width:
        for name in PLANS:
            print(name, json.dumps(free_widths(name)))
    if args.scene:
        measure(args.scene, args.robot, args.iterations, args.budget, args.route)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
