"""`hyperguider plan`: plan headless (the learning loop, or `--global-only` the global A*),
print the per-iteration table and write the files the flags ask for (JSON table, path, bag or
MCAP, Nav2 waypoints). Argument parsing and wiring only; the work is the Session's."""

from __future__ import annotations

import argparse
import json
import sys
import time

from .cli_args import add_gait_argument, add_obstacle_argument, add_scene_arguments
from .errors import HyperGuiderError


def add_plan(sub) -> None:
    """The `plan` subcommand's arguments."""
    p = sub.add_parser("plan", help="plan headless and print the per-iteration table")
    add_scene_arguments(p)
    add_obstacle_argument(p)
    add_gait_argument(p)
    p.add_argument("--global-only", action="store_true", help="only the global A* path")
    p.add_argument("--json", default=None, metavar="FILE", help="also write the table as JSON")
    p.add_argument(
        "--path", default=None, metavar="FILE", help="write the final path (hyperguider-path JSON)"
    )
    p.add_argument(
        "--export",
        default=None,
        metavar="PATH",
        help="write the plan: .json, .mcap (Foxglove) or no extension (a ROS 2 bag folder)",
    )
    p.add_argument(
        "--format",
        choices=("json", "mcap", "rosbag2"),
        default=None,
        help="export format (default: from the --export extension)",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=0.3,
        metavar="M_S",
        help="upper bound on the exported walk's trunk speed (default 0.3 m/s; docs/formats.md)",
    )
    p.add_argument(
        "--storage",
        choices=("sqlite3", "mcap"),
        default="sqlite3",
        help="storage of an exported ROS 2 bag (default sqlite3, .db3)",
    )
    p.add_argument(
        "--frame-prefix",
        default="",
        metavar="PREFIX",
        help="put PREFIX (e.g. plan/) before the robot's frames and the topics of an exported "
        "bag or MCAP (not /tf, /tf_static or map), to show the plan beside a running robot",
    )
    p.add_argument(
        "--nav2",
        default=None,
        metavar="FILE.yaml",
        help="also write the followed path as Nav2 waypoints (a FollowWaypoints goal)",
    )
    p.add_argument(
        "--nav2-spacing",
        type=float,
        default=0.5,
        metavar="M",
        help="metres of path between two Nav2 waypoints (default 0.5)",
    )
    p.add_argument(
        "--waypoints-yaml",
        default=None,
        metavar="FILE",
        help="plan the route of a Nav2 waypoint YAML: its last pose is the goal, the others "
        "waypoints",
    )
    p.set_defaults(func=run_plan)


def run_plan(args: argparse.Namespace) -> int:
    """Plan headless: the per-iteration table, then the files the flags ask for."""
    from .preflight import check_output_file

    json_out = check_output_file(args.json, (".json",)) if args.json else None
    path_out = check_output_file(args.path, (".json",)) if args.path else None
    if args.export:  # a bad target fails now, not after the plan
        from .export import check_export

        check_export(
            args.export, format=args.format, speed=args.speed, frame_prefix=args.frame_prefix
        )
    nav2_out = check_output_file(args.nav2, (".yaml", ".yml")) if args.nav2 else None
    if nav2_out is not None:
        from .export.nav2 import check_spacing

        check_spacing(args.nav2_spacing)
    if args.waypoints_yaml:  # a bad route fails now, not after the maps are built
        from .export.nav2 import read_nav2_waypoints

        read_nav2_waypoints(args.waypoints_yaml)
    if args.global_only and (args.path or args.export or args.nav2):
        from .errors import ExportError

        raise ExportError("--path, --export and --nav2 write the local path: drop --global-only")
    if args.frame_prefix and not args.export:
        from .errors import ExportError

        raise ExportError("--frame-prefix names the frames of an --export bag or MCAP: add one")
    from .planning.local_types import gait_params
    from .session import Session

    t0 = time.perf_counter()
    with Session(
        args.scene, args.robot, voxel_size=args.voxel_size, autoplan=False,
        params=gait_params(args.gait),
    ) as session:  # fmt: skip
        from .scene_info import load_warnings
        from .session import OperatorNotice

        standable = session.snapshot().standable
        assert standable is not None  # published when the session's maps are built
        _print_warnings(load_warnings(session.model, standable.cells))

        def note(ev) -> None:
            if isinstance(ev, OperatorNotice):
                print(f"note: {ev.message}", flush=True)

        session.subscribe(note)
        for center, size, yaw in args.obstacle or []:
            session.add_obstacle(center, size, yaw)
        if args.waypoints_yaml:
            n = session.import_waypoints(args.waypoints_yaml)
            print(f"route from {args.waypoints_yaml}: {n} waypoints, then the goal", flush=True)
        setup = time.perf_counter() - t0
        spec = session.model.spec
        header = (
            f"scene {session.scene.name}  robot {session.robot.name}  voxel {spec.voxel_size:g} m"
        )
        if args.global_only:
            t1 = time.perf_counter()
            plan = session.plan_global()
            dt = time.perf_counter() - t1
            n_standable = int(standable.cells.sum())
            print(f"{header}  grid {spec.shape}")
            print(f"standable cells {n_standable}  (maps built in {setup:.2f} s)")
            print(
                f"global path: cost {plan.cost:.3f} voxels ({plan.cost * spec.voxel_size:.3f} m)"
                f"  cells {len(plan.cells)}  expansions {plan.expansions}  time {dt * 1000:.1f} ms"
            )
            return 0
        result = session.learn(args.max_iterations)
        if result is None:  # only another thread's request replaces it; none here
            raise HyperGuiderError("the learning run was replaced by a newer request")
        print(f"{header}  (setup {setup:.2f} s)")
        print(result.table())
        print(
            f"{'converged' if result.converged else 'not converged'} after "
            f"{len(result.iterations)} iterations, {result.total_time_s:.2f} s in all"
        )
        if json_out is not None:
            doc = {
                "scene": session.scene.name,
                "robot": session.robot.name,
                "voxel_size": spec.voxel_size,
                **result.to_dict(),
            }
            json_out.parent.mkdir(parents=True, exist_ok=True)
            json_out.write_text(json.dumps(doc, indent=2) + "\n")
            print(f"wrote {json_out}")
        for target, fmt in ((path_out, "json"), (args.export, args.format)):
            if target:
                out = session.export(
                    target,
                    format=fmt,
                    speed=args.speed,
                    storage=args.storage,
                    frame_prefix="" if fmt == "json" else args.frame_prefix,
                )
                print(f"wrote {out}")
        if nav2_out is not None:
            from .export import plan_export
            from .export.nav2 import write_nav2_waypoints

            out = write_nav2_waypoints(plan_export(session), nav2_out, spacing=args.nav2_spacing)
            print(f"wrote {out}")
        return 0 if result.iterations and result.iterations[-1].reached_goal else 1


def _print_warnings(lines: list[str]) -> None:
    for line in lines:
        print(f"warning: {line}", file=sys.stderr, flush=True)


__all__ = ["add_plan", "run_plan"]
