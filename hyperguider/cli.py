"""`hyperguider` command line: argument parsing and wiring only."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import NoReturn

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


def _int_range(lo: int, hi: int | None, what: str):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} must be an integer, got {text!r}") from None
        if value < lo or (hi is not None and value > hi):
            bound = f"{lo}..{hi}" if hi is not None else f">= {lo}"
            raise argparse.ArgumentTypeError(f"{what} must be {bound}, got {value}")
        return value

    return parse


def _voxel_size(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"voxel size must be a number, got {text!r}") from None
    if not (math.isfinite(value) and 0.005 <= value <= 1.0):
        raise argparse.ArgumentTypeError(f"voxel size must be 0.005..1 m, got {text}")
    return value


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


def _print_warnings(lines: list[str]) -> None:
    for line in lines:
        print(f"warning: {line}", file=sys.stderr, flush=True)


def _cmd_robots(args: argparse.Namespace) -> int:
    from .robot import list_robots

    for name, description in list_robots():
        print(f"{name:<10} {description}")
    return 0


def add_gait_argument(p: argparse.ArgumentParser) -> None:
    """`--gait paper|crawl` (docs/robots.md: the crawl passes every rule on go1, go2, a1 so far)."""
    p.add_argument(
        "--gait",
        choices=("paper", "crawl"),  # planning.local_types.GAITS, not imported at start-up
        default="paper",
        help="the paper's gait (default) or a quasi-static crawl that keeps the robot balanced "
        "(every validator rule passes on go1, go2, a1; ~6x the planning time)",
    )


def _cmd_plan(args: argparse.Namespace) -> int:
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

        _print_warnings(load_warnings(session.model, session.snapshot().standable.cells))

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
            standable = int(session.snapshot().standable.cells.sum())
            print(f"{header}  grid {spec.shape}")
            print(f"standable cells {standable}  (maps built in {setup:.2f} s)")
            print(
                f"global path: cost {plan.cost:.3f} voxels ({plan.cost * spec.voxel_size:.3f} m)"
                f"  cells {len(plan.cells)}  expansions {plan.expansions}  time {dt * 1000:.1f} ms"
            )
            return 0
        result = session.learn(args.max_iterations)
        print(f"{header}  (setup {setup:.2f} s)")
        print(result.table())
        if result.impassable is not None:  # learning's verdict, or the global search's
            print(result.impassable.text)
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


def _cmd_serve(args: argparse.Namespace) -> int:
    from .preflight import check_port, check_session_target

    # The checks that need no loading come first, so a typo fails within a second.
    if args.port is not None:
        check_port(args.host, args.port)
    if args.session is not None:
        check_session_target(args.session)
    if args.foxglove is not None:
        check_port("127.0.0.1", args.foxglove)
    from .serve import serve

    if (args.tls_cert is None) != (args.tls_key is None):
        raise HyperGuiderError("--tls-cert and --tls-key go together")

    serve(
        args.scene,
        args.robot,
        host=args.host,
        port=args.port,
        session_file=args.session,
        export_dir=Path(args.export_dir),
        open_browser=args.open,
        xr_port=args.xr_port,
        token=args.token,
        no_token=args.no_token,
        tls=(args.tls_cert, args.tls_key) if args.tls_cert else None,
        origins=tuple(args.allow_origin),
        foxglove_port=args.foxglove,
    )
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
        "--voxel-size", type=_voxel_size, default=None, help="0.005..1 m (default: the scene's)"
    )
    p.add_argument(
        "--no-maps", action="store_true", help="geometry only: skip the robot and standable maps"
    )
    p.set_defaults(func=_cmd_scene_info)
    p = sub.add_parser("robots", help="list the supported robots")
    p.set_defaults(func=_cmd_robots)

    p = sub.add_parser("plan", help="plan headless and print the per-iteration table")
    p.add_argument("--scene", default="stairs10", help="built-in scene name or a .toml path")
    p.add_argument("--robot", default=None, help="robot name or URDF path (default: the scene's)")
    p.add_argument(
        "--voxel-size", type=_voxel_size, default=None, help="0.005..1 m (default: the scene's)"
    )
    p.add_argument("--max-iterations", type=_int_range(1, 1000, "max iterations"), default=10)
    p.add_argument(
        "--obstacle",
        type=_obstacle,
        action="append",
        metavar="cx,cy,cz,sx,sy,sz[,yaw_deg]",
        help="a virtual obstacle box (repeatable)",
    )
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
    p.set_defaults(func=_cmd_plan)

    p = sub.add_parser("serve", help="run the operator app (prints the URL)")
    p.add_argument("--scene", default="stairs10", help="built-in scene name or a .toml path")
    p.add_argument("--robot", default=None, help="robot name or URDF path (default: the scene's)")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1; another one lets other machines in with "
        "the token, see docs/security.md)",
    )
    p.add_argument(
        "--port",
        type=_int_range(1, 65535, "port"),
        default=None,
        help="TCP port (default: 8080, or the next free one, which is then said; an explicit "
        "port that is busy is an error)",
    )
    p.add_argument(
        "--session",
        default=None,
        metavar="FILE",
        help="resume this session file, or start a new one saved there; autosaved to it "
        "(default: the user data folder, printed at start)",
    )
    p.add_argument("--export-dir", default="hyperguider-exports", help="screenshots, saves")
    p.add_argument("--open", action="store_true", help="open a browser on the URL")
    p.add_argument("--xr-port", type=int, default=None, help="XR client port (default port+1)")
    p.add_argument(
        "--token", default=None, help="app + XR access token (default: a random one per start)"
    )
    p.add_argument(
        "--no-token",
        action="store_true",
        help="no access token (loopback only; the Origin is still checked)",
    )
    p.add_argument(
        "--allow-origin",
        action="append",
        default=[],
        metavar="URL",
        help="also accept browser pages from this origin (scheme://host[:port]; repeatable)",
    )
    p.add_argument(
        "--tls-cert",
        default=None,
        metavar="PEM",
        help="serve the desktop app and XR over HTTPS/WSS",
    )
    p.add_argument("--tls-key", default=None, metavar="PEM", help="the --tls-cert's key")
    p.add_argument(
        "--foxglove",
        type=_int_range(1, 65535, "Foxglove port"),
        nargs="?",
        const=8765,
        default=None,
        metavar="PORT",
        help="also stream the session live to Foxglove (WebSocket on 127.0.0.1, default port "
        "8765; loopback only, see docs/foxglove.md)",
    )
    p.set_defaults(func=_cmd_serve)

    p = sub.add_parser("cert", help="make a self-signed TLS pair for the XR client on the LAN")
    p.add_argument("--out-dir", default="hyperguider-cert")
    p.add_argument("--host", action="append", default=None, help="extra name or IP (repeatable)")
    p.add_argument("--days", type=int, default=365)
    p.set_defaults(func=_cmd_cert)

    from .experiment_cmd import add_experiment
    from .render_cmd import add_render
    from .simulate_cmd import add_simulate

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
