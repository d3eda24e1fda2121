"""`hyperguider` command line: argument parsing and wiring only."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from .errors import HyperGuiderError


def _obstacle(text: str) -> tuple[tuple[float, float, float], tuple[float, float, float], float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"obstacle {text!r}: numbers expected") from None
    if len(values) not in (6, 7) or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(
            f"obstacle {text!r}: expected cx,cy,cz,sx,sy,sz[,yaw_deg] (finite numbers)"
        )
    yaw = math.radians(values[6]) if len(values) == 7 else 0.0
    return tuple(values[:3]), tuple(values[3:6]), yaw


def _cmd_scenes(args: argparse.Namespace) -> int:
    from .scene import list_scenes

    for name, description in list_scenes():
        print(f"{name:<14} {description}")
    return 0


def _cmd_robots(args: argparse.Namespace) -> int:
    from .robot import list_robots

    for name, description in list_robots():
        print(f"{name:<10} {description}")
    return 0


def _cmd_plan(args: argparse.Namespace) -> int:
    if args.global_only:
        return _plan_global_only(args)
    from .session import Session

    if args.export:  # a bad target fails now, not after the plan
        from .export import check_export

        check_export(args.export, format=args.format, speed=args.speed)
    t0 = time.perf_counter()
    with Session(args.scene, args.robot, voxel_size=args.voxel_size, autoplan=False) as session:
        for center, size, yaw in args.obstacle or []:
            session.add_obstacle(center, size, yaw)
        setup = time.perf_counter() - t0
        result = session.learn(args.max_iterations)
        print(
            f"scene {session.scene.name}  robot {session.robot.name}  "
            f"voxel {session.world.spec.voxel_size:g} m  (setup {setup:.2f} s)"
        )
        print(result.table())
        print(
            f"{'converged' if result.converged else 'not converged'} after "
            f"{len(result.iterations)} iterations, {result.total_time_s:.2f} s in all"
        )
        if args.json:
            doc = {
                "scene": session.scene.name,
                "robot": session.robot.name,
                "voxel_size": session.world.spec.voxel_size,
                **result.to_dict(),
            }
            Path(args.json).write_text(json.dumps(doc, indent=2) + "\n")
            print(f"wrote {args.json}")
        for target, fmt in ((args.path, "json"), (args.export, args.format)):
            if target:
                out = session.export(target, format=fmt, speed=args.speed, storage=args.storage)
                print(f"wrote {out}")
        return 0 if result.iterations and result.iterations[-1].reached_goal else 1


def _plan_global_only(args: argparse.Namespace) -> int:
    from .planning.world import PlanningWorld
    from .robot import load_robot
    from .scene import load_scene
    from .session.state import make_box

    scene = load_scene(args.scene)
    robot = load_robot(args.robot or scene.robot)
    t0 = time.perf_counter()
    world = PlanningWorld(scene, robot, args.voxel_size)
    world.sync_obstacles(
        {k + 1: make_box(c, s, y) for k, (c, s, y) in enumerate(args.obstacle or [])}
    )
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    plan = world.plan_global(world.seat(scene.start), world.seat(scene.goal))
    dt = time.perf_counter() - t1
    spec = world.spec
    print(f"scene {scene.name}  robot {robot.name}  voxel {spec.voxel_size:g} m  grid {spec.shape}")
    print(f"standable cells {int(world.standable.sum())}  (maps built in {build:.2f} s)")
    print(
        f"global path: cost {plan.cost:.3f} voxels ({plan.cost * spec.voxel_size:.3f} m)  "
        f"cells {len(plan.cells)}  expansions {plan.expansions}  time {dt * 1000:.1f} ms"
    )
    return 0


def _cmd_serve(args: argparse.Namespace) -> int:
    from .app import serve

    serve(
        args.scene,
        args.robot,
        host=args.host,
        port=args.port,
        session_file=args.session,
        export_dir=Path(args.export_dir),
        open_browser=args.open,
    )
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from .app import render_png

    out = render_png(
        args.scene,
        Path(args.out),
        session_file=args.session,
        width=args.width,
        height=args.height,
        robot=args.robot,
        learn=args.learn,
    )
    print(f"wrote {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hyperguider",
        description="Human-in-the-loop path planning for quadruped robots.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("scenes", help="list the built-in scenes")
    p.set_defaults(func=_cmd_scenes)
    p = sub.add_parser("robots", help="list the supported robots")
    p.set_defaults(func=_cmd_robots)

    p = sub.add_parser("plan", help="plan headless and print the per-iteration table")
    p.add_argument("--scene", default="stairs10", help="built-in scene name or a .toml path")
    p.add_argument("--robot", default=None, help="robot name or URDF path (default: the scene's)")
    p.add_argument("--voxel-size", type=float, default=None, help="metres (default: the scene's)")
    p.add_argument("--max-iterations", type=int, default=10)
    p.add_argument(
        "--obstacle",
        type=_obstacle,
        action="append",
        metavar="cx,cy,cz,sx,sy,sz[,yaw_deg]",
        help="a virtual obstacle box (repeatable)",
    )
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
        help="nominal gait speed that times the exported walk (default 0.3 m/s)",
    )
    p.add_argument(
        "--storage",
        choices=("sqlite3", "mcap"),
        default="sqlite3",
        help="storage of an exported ROS 2 bag (default sqlite3, .db3)",
    )
    p.set_defaults(func=_cmd_plan)

    p = sub.add_parser("serve", help="run the operator app (prints the URL)")
    p.add_argument("--scene", default="stairs10", help="built-in scene name or a .toml path")
    p.add_argument("--robot", default=None, help="robot name or URDF path (default: the scene's)")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1; anything else exposes an unauthenticated "
        "server, see docs/security.md)",
    )
    p.add_argument("--port", type=int, default=8080)
    p.add_argument("--session", default=None, metavar="FILE", help="resume a saved session")
    p.add_argument("--export-dir", default="hyperguider-exports", help="screenshots, saves")
    p.add_argument("--open", action="store_true", help="open a browser on the URL")
    p.set_defaults(func=_cmd_serve)

    p = sub.add_parser("render", help="screenshot a scene and its plan headless (needs chromium)")
    p.add_argument("--scene", default="stairs10")
    p.add_argument("--robot", default=None)
    p.add_argument("--session", default=None, metavar="FILE")
    p.add_argument("--out", required=True, metavar="FILE.png")
    p.add_argument("--width", type=int, default=1280)
    p.add_argument("--height", type=int, default=720)
    p.add_argument("--learn", type=int, default=0, help="learning iterations before the shot")
    p.set_defaults(func=_cmd_render)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except HyperGuiderError as exc:
        print(f"hyperguider: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
