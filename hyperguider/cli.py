"""`hyperguider` command line: the parser and the small subcommands (scenes, scene-info,
robots, cert); each larger subcommand is its own module (plan_cmd, serve_cmd, render_cmd,
experiment_cmd, simulate_cmd), its shared flags are cli_args'. Argument parsing and wiring only."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import NoReturn

from .cli_args import voxel_size
from .errors import HyperGuiderError
from .experiment_cmd import add_experiment
from .plan_cmd import add_plan
from .render_cmd import add_render
from .serve_cmd import add_serve
from .simulate_cmd import add_simulate


def _cmd_scenes(args: argparse.Namespace) -> int:
    from .scene import list_scenes

    for name, description in list_scenes():
        print(f"{name:<14} {description}")
    return 0


def _cmd_scene_info(args: argparse.Namespace) -> int:
    from .robot import load_robot
    from .scene import load_scene
    from .scene_info import scene_report

    path = Path(args.file)
    # A mesh or point-cloud file (or a ROS 2 bag folder) alone: its geometry, before writing
    # a scene for it.
    bare = path.suffix.lower() != ".toml" and (path.is_file() or (path / "metadata.yaml").is_file())
    if bare:
        from .scene import file_scene

        scene = file_scene(path, {"up_axis": args.up_axis, "scale": _scale_value(args.scale)})
    elif args.up_axis != "z" or args.scale != "1":
        raise HyperGuiderError("--up-axis and --scale are for a bare mesh or scan file")
    else:
        scene = load_scene(args.file)
    robot = None if args.no_maps or bare else load_robot(args.robot or scene.robot)
    print(scene_report(scene, robot, args.voxel_size).text())
    return 0


def _scale_value(text: str):
    """--scale: a unit name or a number (the scene file's `scale`)."""
    try:
        return float(text)
    except ValueError:
        return text


def _cmd_robots(args: argparse.Namespace) -> int:
    from .robot import list_robots

    for name, description in list_robots():
        print(f"{name:<10} {description}")
    return 0


def _cmd_cert(args: argparse.Namespace) -> int:
    from .xr import make_self_signed

    cert, key, hosts = make_self_signed(Path(args.out_dir), args.host, days=args.days)
    print(f"wrote {cert} and {key} for {', '.join(hosts)} (self-signed, {args.days} days)")
    print(f"serve with: hyperguider serve --host 0.0.0.0 --tls-cert {cert} --tls-key {key}")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error as one line (no usage block) and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="hyperguider",
        description="Human-in-the-loop path planning for quadruped robots.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("scenes", help="list the built-in scenes")
    p.set_defaults(func=_cmd_scenes)
    p = sub.add_parser(
        "scene-info",
        help="what a scene holds: bounds, imports, units, up axis, where the robot can stand",
    )
    p.add_argument(
        "file",
        metavar="FILE",
        help="a scene file (.toml), a built-in's name, or a bare mesh or point-cloud file",
    )
    p.add_argument(
        "--up-axis",
        default="z",
        choices=("z", "y", "x", "-z", "-y", "-x"),
        help="bare file: its up axis (default z; write --up-axis=-y for a minus sign)",
    )
    p.add_argument(
        "--scale", default="1", help="bare file: a unit name (in, ft, cm, mm, m) or a factor"
    )
    p.add_argument("--robot", default=None, help="robot name or URDF path (default: the scene's)")
    p.add_argument(
        "--voxel-size", type=voxel_size, default=None, help="0.005..1 m (default: the scene's)"
    )
    p.add_argument(
        "--no-maps", action="store_true", help="geometry only: skip the robot and standable maps"
    )
    p.set_defaults(func=_cmd_scene_info)
    p = sub.add_parser("robots", help="list the supported robots")
    p.set_defaults(func=_cmd_robots)
    add_plan(sub)
    add_serve(sub)

    p = sub.add_parser("cert", help="make a self-signed TLS pair for the XR client on the LAN")
    p.add_argument("--out-dir", default="hyperguider-cert")
    p.add_argument("--host", action="append", default=None, help="extra name or IP (repeatable)")
    p.add_argument("--days", type=int, default=365)
    p.set_defaults(func=_cmd_cert)

    add_render(sub)
    add_experiment(sub)
    add_simulate(sub)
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
