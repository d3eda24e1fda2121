"""`hyperguider render`: a PNG of a scene and its plan, drawn by the app in headless Chromium
(the `render` extra), with its camera and cutaway options. Argument parsing and wiring only."""

from __future__ import annotations

import argparse
from pathlib import Path

from .cli_args import int_range


def add_render(sub) -> None:
    """The `render` subcommand's arguments."""
    p = sub.add_parser(
        "render",
        help="screenshot a scene and its plan headless (needs the render extra and a Chromium)",
    )
    p.add_argument("--scene", default="stairs10")
    p.add_argument("--robot", default=None)
    p.add_argument("--session", default=None, metavar="FILE")
    p.add_argument("--out", required=True, metavar="FILE.png")
    p.add_argument("--width", type=int_range(16, 4096, "width"), default=1280)
    p.add_argument("--height", type=int_range(16, 4096, "height"), default=720)
    p.add_argument(
        "--learn",
        type=int_range(0, 1000, "learning iterations"),
        default=0,
        help="learning iterations before the shot",
    )
    _add_render_view(p)
    p.set_defaults(func=run_render)


def run_render(args: argparse.Namespace) -> int:
    """Render one PNG of the scene and its plan in headless Chromium."""
    from .browser import render_ready
    from .preflight import InputError, check_output_file

    out = check_output_file(args.out, (".png",))
    if args.session is not None and not Path(args.session).is_file():
        raise InputError(f"{args.session}: session file not found")
    if (args.camera is None) != (args.look_at is None):
        raise InputError("--camera and --look-at go together")
    render_ready()
    from .app import render_png

    written = render_png(
        args.scene,
        out,
        session_file=args.session,
        width=args.width,
        height=args.height,
        robot=args.robot,
        learn=args.learn,
        view=args.view,
        camera=None if args.camera is None else (args.camera, args.look_at),
        cut_above=args.cut_above,
        ghost=args.ghost,
        frame=args.frame,
        look=args.look,
    )
    print(f"wrote {written}")
    return 0


def _point(text: str) -> tuple[float, float, float]:
    from .app._views import ViewError, parse_point

    try:
        return parse_point(text, "a point")
    except ViewError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _cut(text: str) -> float | str | None:
    """`--cut-above Z|off|scene`: metres, no cut, or the scene file's `cut_above`."""
    if text.strip().lower() in ("off", "none"):
        return None
    if text.strip().lower() == "scene":
        return "scene"
    try:
        z = float(text)
    except ValueError:
        msg = f"cut height must be metres or 'off', got {text!r}"
        raise argparse.ArgumentTypeError(msg) from None
    if z != z or abs(z) > 1e6:
        raise argparse.ArgumentTypeError(f"cut height must be a finite number, got {text!r}")
    return z


def _add_render_view(p: argparse.ArgumentParser) -> None:
    """`render`'s camera and cutaway options (docs/operator.md, Rendering)."""
    p.add_argument("--view", choices=("iso", "top", "side", "follow"), default="iso",
                   help="camera: iso (default), top (a floor plan with --cut-above), side, "
                   "follow (behind the robot)")  # fmt: skip
    p.add_argument("--camera", type=_point, default=None, metavar="X,Y,Z",
                   help="camera position, m (with --look-at; overrides --view)")  # fmt: skip
    p.add_argument("--look-at", type=_point, default=None, metavar="X,Y,Z")
    p.add_argument("--cut-above", type=_cut, default="scene", metavar="Z|off|scene",
                   help="hide geometry above this height, m; off: no cut; scene (default): the "
                   "scene file's cut_above, if any")  # fmt: skip
    p.add_argument("--ghost", action="store_true", help="draw the cut-away part faint")
    p.add_argument("--frame", type=int_range(0, None, "frame"), default=None,
                   help="local-path state the robot shows (default: the last)")  # fmt: skip
    p.add_argument("--look", choices=("report", "app"), default="report",
                   help="report: flat light, fast (default); app: the app's shadows and "
                   "lighting, slow in software WebGL")  # fmt: skip


__all__ = ["add_render", "run_render"]
