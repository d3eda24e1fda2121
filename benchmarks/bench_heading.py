"""Heading-aware against position-only global search (issue 21): time and expansions.

    PYTHONPATH=. python benchmarks/bench_heading.py                        # built-ins + 50 m
    PYTHONPATH=. python benchmarks/bench_heading.py --side 10 --max-expansions 200000

For each scene, with go1 at the scene's voxel size: one PlanningWorld, then the first global
plan start -> goal with the position-only search (`grid_astar` through `GlobalPlanner`) and
with the heading-aware one (`heading_astar`), each timed on its own after a warm-up plan on a
3x3x3 grid and a first untimed plan on the scene itself (so numba's compilation is not
counted; the second plan of each is timed), with the expansions, the backward
heuristic search's expansions, the plan's cost (voxels) and its cell count. The heading
search is bounded by `--max-expansions` (a bounded run ends as partial and says so). The
building is `hyperguider.scene.building`'s generated two-storey building (as in
bench_scale.py, built in memory here), start on the ground floor, goal upstairs; its grid
plans with the coarse guide in both searches. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import time

SCENES = ("stairs10", "doorway", "corridor", "trap", "two-level", "apartment", "office")


def _one(name: str, world, scene, max_expansions: int) -> dict:
    from hyperguider.planning.heading_astar import heading_of_yaw

    start, goal = world.seat(scene.start), world.seat(scene.goal)
    row: dict = {"scene": name, "cells": int(world.standable.size)}
    row["standable"] = int(world.standable.sum())
    for mode in ("position", "heading"):
        world.heading_aware = mode == "heading"
        planner = world.global_planner()
        cells = (world.snap(start, "start"), [world.snap(goal, "goal")])
        kw = {}
        if mode == "heading":
            kw = dict(start_heading=heading_of_yaw(start.yaw, world.footprints().headings))
        for _ in range(2):  # the first call may still compile for this scene's array types
            t, c = time.perf_counter(), time.process_time()
            plan = planner.plan(
                cells[0], cells[1], position_weights=world.weights_for_search(_no_weights()),
                max_expansions=max_expansions, **kw,
            )  # fmt: skip
        row[mode] = dict(
            s=time.perf_counter() - t,
            cpu_s=time.process_time() - c,
            expansions=int(plan.expansions),
            cost=float(plan.cost),
            n=len(plan.cells),
            partial=bool(plan.partial),
            back=int(plan.heuristic_expansions),
        )
    return row


def _no_weights():
    from hyperguider.mapping import PositionWeights

    return PositionWeights()


def _warm() -> None:
    from hyperguider.planning.heading_astar import warm_kernels

    warm_kernels()  # what PlanningWorld does on its background thread


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="*", default=list(SCENES))
    ap.add_argument("--side", type=float, default=50.0, help="building side (m); 0 skips it")
    ap.add_argument("--max-expansions", type=int, default=3_000_000)
    args = ap.parse_args()

    from hyperguider import load_robot
    from hyperguider.planning.world import PlanningWorld
    from hyperguider.scene import load_scene

    robot = load_robot("go1")
    _warm()
    rows = []
    for name in args.scenes:
        scene = load_scene(name)
        rows.append(_one(name, PlanningWorld(scene, robot), scene, args.max_expansions))
        print(_line(rows[-1]), flush=True)
    if args.side > 0:
        from hyperguider.scene.building import building_scene

        scene = building_scene(args.side)
        world = PlanningWorld(scene, robot)
        world.plan_global(world.seat(scene.start), world.seat(scene.goal))  # the guide's field
        rows.append(_one(f"building {args.side:g} m", world, scene, args.max_expansions))
        print(_line(rows[-1]), flush=True)
    print()
    print("| scene | grid cells | standable | position-only: time (cpu), expansions, cost | "
          "heading-aware: time (cpu), expansions, cost | expansions ratio |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(_line(r))


def _line(r: dict) -> str:
    def cell(d: dict) -> str:
        part = " **partial**" if d["partial"] else ""
        back = f" (+{d['back']:,} heuristic)" if d["back"] else ""
        return (f"{d['s'] * 1e3:.1f} ms ({d['cpu_s'] * 1e3:.1f}), {d['expansions']:,}{back}, "
                f"{d['cost']:.2f}{part}")  # fmt: skip

    ratio = r["heading"]["expansions"] / max(r["position"]["expansions"], 1)
    return (f"| {r['scene']} | {r['cells']:,} | {r['standable']:,} | {cell(r['position'])} | "
            f"{cell(r['heading'])} | {ratio:.2f}x |")  # fmt: skip


if __name__ == "__main__":
    main()
