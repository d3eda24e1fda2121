"""`hyperguider simulate`: plan as `plan` does (or read an exported path document) and replay
the plan in MuJoCo physics (hyperguider.sim). Wiring only; kept out of cli.py so the command
is one file."""

from __future__ import annotations

import argparse
import json
import sys

from .cli_args import number


def add_simulate(sub) -> None:
    """The `simulate` subcommand's arguments."""
    from .cli_args import add_gait_argument, add_scene_arguments

    p = sub.add_parser("simulate", help="replay a plan in MuJoCo physics (the `sim` extra)")
    add_scene_arguments(
        p,
        scene_default=None,
        scene_help="scene name or .toml (default: the --path's, else stairs10)",
    )
    p.add_argument(
        "--path", default=None, metavar="FILE", help="replay this hyperguider-path JSON, no plan"
    )
    add_gait_argument(p)
    p.add_argument("--json", default=None, metavar="OUT", help="write the report as JSON")
    p.add_argument("--video", default=None, metavar="OUT.mp4", help="offscreen video, if possible")
    p.add_argument(
        "--speed",
        type=float,
        default=0.3,
        metavar="M_S",
        help="upper bound on the trunk's speed when timing a plan (default 0.3 m/s)",
    )
    p.add_argument(
        "--time-scale",
        type=_time_scale,
        default=None,
        metavar="K",
        help="replay the time law's times stretched by K (default "
        f"{_default_scale():g}: slower than the time law; docs/simulate.md)",
    )
    p.add_argument(
        "--joint-linear",
        action="store_true",
        help="track the joints linearly from state to state (the exported trajectory as it "
        "stands), not the motion the planner checked between them",
    )
    p.set_defaults(func=run_simulate)


def _default_scale() -> float:
    from .sim import TIME_SCALE

    return TIME_SCALE


def _time_scale(text: str) -> float:
    v = number(text, "time scale")
    if not (0.1 <= v <= 100):
        raise argparse.ArgumentTypeError(f"time scale must be between 0.1 and 100, got {v:g}")
    return v


def _progress(fraction: float) -> None:
    print(f"\rsimulating {fraction * 100:5.1f} %", end="", file=sys.stderr, flush=True)


def run_simulate(args: argparse.Namespace) -> int:
    from .preflight import check_output_file
    from .sim import require_mujoco

    require_mujoco()  # before any planning is spent
    json_out = check_output_file(args.json, (".json",)) if args.json else None
    video = str(check_output_file(args.video, (".mp4",))) if args.video else None
    from .export._plan import check_speed

    check_speed(args.speed)
    quiet = not sys.stderr.isatty()
    replay = {"motion": not args.joint_linear}
    if args.time_scale is not None:
        replay["time_scale"] = args.time_scale
    progress = None if quiet else _progress
    if args.path:
        from .export import read_path_document
        from .robot import load_robot
        from .scene import load_scene
        from .sim import simulate_document

        doc = read_path_document(args.path)
        planned_in = doc.header.get("scene")
        scene = load_scene(args.scene or planned_in or "stairs10")
        if planned_in and scene.name != planned_in:
            print(f"note: the path was planned in {planned_in!r}, replayed in {scene.name!r}")
        robot = load_robot(args.robot or doc.header.get("robot") or scene.robot)
        report = simulate_document(doc, scene, robot, video=video, progress=progress, **replay)
        names = (scene.name, robot.name)
    else:
        from .planning.local_types import gait_params
        from .session import Session

        with Session(
            args.scene or "stairs10", args.robot, voxel_size=args.voxel_size, autoplan=False,
            params=gait_params(args.gait),
        ) as s:  # fmt: skip
            result = s.learn(args.max_iterations)
            print(result.table())
            if not result.iterations or not s.snapshot().result:
                print("no plan to simulate", file=sys.stderr)
                return 1
            report = s.simulate(speed=args.speed, video=video, progress=progress, **replay)
            names = (s.scene.name, s.robot.name)
    if progress is not None:
        print(file=sys.stderr)
    for note in report.notes:
        print(f"note: {note}")
    r = report
    print(
        f"{names[1]} on {names[0]}: {'reached' if r.reached else 'did not reach'} the goal"
        f" (error {r.goal_error_m:.3f} m), {'FELL: ' + r.fall_reason if r.fell else 'did not fall'}"
        f"; tilt error ≤ {r.max_tilt_error_deg:.1f}°, foot slip ≤ {r.max_foot_slip_m * 100:.1f} cm,"
        f" {r.sim_time_s:.1f} s of {r.plan_time_s:.1f} s (time scale {r.time_scale:g})"
        f" simulated in {r.wall_time_s:.1f} s"
        f" ({r.simulator['name']} {r.simulator['version']})"
    )
    if json_out is not None:
        json_out.parent.mkdir(parents=True, exist_ok=True)
        doc = {"scene": names[0], "robot": names[1], **report.to_dict()}
        json_out.write_text(json.dumps(doc, indent=1) + "\n")
        print(f"wrote {json_out}")
    return 0 if r.reached and not r.fell else 1
