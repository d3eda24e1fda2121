"""`hyperguider experiment`: the paper's experiments (autonomous, guided, the operator study,
a sweep over scenes, robots and voxel sizes) as report folders, on a local process pool or
Ray. Argument parsing and wiring only; the work is `hyperguider.experiments`'s."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .cli_args import obstacle_box


def _boxes(text: str) -> list:
    """`--boxes "cx,cy,cz,sx,sy,sz[,yaw_deg];..."`: boxes as (cx, cy, cz, sx, sy, sz, yaw)."""
    return [(*c, *s, y) for c, s, y in (obstacle_box(t) for t in text.split(";") if t.strip())]


def _param(text: str) -> tuple[str, object]:
    """`--param NAME=VALUE`: a planner parameter override (VALUE as JSON, e.g. 100, null)."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"param {text!r}: expected NAME=VALUE")
    try:
        return name.strip(), json.loads(value)
    except json.JSONDecodeError:
        raise argparse.ArgumentTypeError(f"param {text!r}: VALUE must be a number") from None


def run_experiment(args: argparse.Namespace) -> int:
    """Run one experiment kind into its report folder."""
    from . import experiments as ex

    opts = ex.RunOptions(
        out=Path(args.out) if args.out else None,
        workers=args.workers,
        executor=args.executor,
        address=args.address,
        timeout_s=args.timeout,
        resume=args.resume,
        quiet=args.quiet,
        shots=not args.no_shots,
        max_iterations=args.max_iterations,
        params=dict(args.param or []),
    )
    if args.kind == "sweep":
        from .robot import list_robots
        from .scene import list_scenes

        def split(text: str | None) -> list:
            return [v for v in text.split(",") if v] if text else [None]

        scenes = split(args.scenes) if args.scenes else [n for n, _ in list_scenes()]
        robots = [n for n, _ in list_robots()] if args.robots == "all" else split(args.robots)
        try:
            sizes = [None if v is None else float(v) for v in split(args.voxel_sizes)]
        except ValueError:
            bad = f"--voxel-sizes {args.voxel_sizes!r}: numbers expected"
            raise ex.ExperimentError(bad) from None
        folder = ex.sweep(scenes, robots, sizes, opts)
    elif args.kind == "autonomous":
        folder = ex.autonomous(args.scene, args.robot, args.voxel_size, opts)
    elif args.kind == "guided":
        boxes = [b for group in args.boxes for b in group] if args.boxes else None
        folder = ex.guided(args.scene, args.robot, args.voxel_size, boxes, opts)
    else:
        folder = ex.study(args.scene, args.robot, args.voxel_size, args.trials, args.seed, opts)
    print(f"wrote {folder / 'report.md'} and {folder / 'results.json'}")
    return 0


def add_experiment(sub) -> None:
    """The `experiment` subcommand's arguments."""
    p = sub.add_parser("experiment", help="the paper's experiments as report folders")
    p.add_argument("kind", choices=("autonomous", "guided", "study", "sweep"))
    p.add_argument("--scene", default="stairs10", help="built-in scene name or a .toml path")
    p.add_argument("--robot", default=None, help="robot name or URDF path (default: the scene's)")
    p.add_argument("--voxel-size", type=float, default=None, help="metres (default: the scene's)")
    p.add_argument("--max-iterations", type=int, default=10)
    p.add_argument(
        "--boxes",
        type=_boxes,
        action="append",
        metavar="cx,cy,cz,sx,sy,sz[,yaw_deg];...",
        help="guided: the operator's boxes (default: the scene file's [[operator_box]])",
    )
    p.add_argument(
        "--param",
        type=_param,
        action="append",
        metavar="NAME=VALUE",
        help="planner parameter override, e.g. max_requests=100 (repeatable)",
    )
    p.add_argument("--trials", type=int, default=20, help="study: simulated operators")
    p.add_argument("--seed", type=int, default=0, help="study: seed of the operators' boxes")
    p.add_argument("--scenes", default=None, help="sweep: comma list (default: all built-ins)")
    p.add_argument("--robots", default=None, help="sweep: comma list or 'all' (default: scene's)")
    p.add_argument("--voxel-sizes", default=None, help="sweep: comma list of metres")
    p.add_argument("--out", default=None, metavar="DIR", help="report folder")
    p.add_argument("--workers", type=int, default=2, help="local process pool size")
    p.add_argument("--executor", choices=("local", "ray"), default="local")
    p.add_argument("--address", default=None, help="Ray cluster address (with --executor ray)")
    p.add_argument("--timeout", type=float, default=900.0, help="seconds per trial")
    p.add_argument("--resume", action="store_true", help="skip trials --out already finished")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--no-shots", action="store_true", help="no screenshots (they need chromium)")
    p.set_defaults(func=run_experiment)


__all__ = ["add_experiment", "run_experiment"]
