"""`hyperguider serve`: run the operator app (desktop, XR, optional Foxglove stream) with its
network, token and TLS options. Argument parsing and wiring only; the work is `serve.serve`'s."""

from __future__ import annotations

import argparse
from pathlib import Path

from .cli_args import add_scene_arguments, int_range
from .errors import HyperGuiderError


def add_serve(sub) -> None:
    """The `serve` subcommand's arguments."""
    p = sub.add_parser("serve", help="run the operator app (prints the URL)")
    add_scene_arguments(p, planning=False)
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1; another one lets other machines in with "
        "the token, see docs/security.md)",
    )
    p.add_argument(
        "--port",
        type=int_range(1, 65535, "port"),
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
        type=int_range(1, 65535, "Foxglove port"),
        nargs="?",
        const=8765,
        default=None,
        metavar="PORT",
        help="also stream the session live to Foxglove (WebSocket on 127.0.0.1, default port "
        "8765; loopback only, see docs/foxglove.md)",
    )
    p.set_defaults(func=run_serve)


def run_serve(args: argparse.Namespace) -> int:
    """Check the flags that need no loading, then run the app until it is stopped."""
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


__all__ = ["add_serve", "run_serve"]
