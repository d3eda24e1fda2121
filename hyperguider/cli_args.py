"""The argument types and argument blocks that several `hyperguider` subcommands share, so a
flag reads and checks the same in `plan`, `serve`, `simulate`, `render` and `experiment`."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

SCENE_HELP = "built-in scene name or a .toml path"


def obstacle_box(
    text: str,
) -> tuple[tuple[float, float, float], tuple[float, float, float], float]:
    """`cx,cy,cz,sx,sy,sz[,yaw_deg]`: a box as (center, size, yaw in radians)."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"obstacle {text!r}: numbers expected") from None
    if len(values) not in (6, 7) or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(
            f"obstacle {text!r}: expected cx,cy,cz,sx,sy,sz[,yaw_deg] (finite numbers)"
        )
    yaw = math.radians(values[6]) if len(values) == 7 else 0.0
    return (values[0], values[1], values[2]), (values[3], values[4], values[5]), yaw


def int_range(lo: int, hi: int | None, what: str) -> Callable[[str], int]:
    """An argparse type: an integer in lo..hi (no upper bound where hi is None)."""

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


def number(text: str, what: str) -> float:
    """`text` as a float, or the argparse error that names `what`."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be a number, got {text!r}") from None


def voxel_size(text: str) -> float:
    """An argparse type: a voxel size in metres, 0.005..1."""
    value = number(text, "voxel size")
    if not (math.isfinite(value) and 0.005 <= value <= 1.0):
        raise argparse.ArgumentTypeError(f"voxel size must be 0.005..1 m, got {text}")
    return value


def add_scene_arguments(
    p: argparse.ArgumentParser,
    *,
    scene_default: str | None = "stairs10",
    scene_help: str = SCENE_HELP,
    planning: bool = True,
) -> None:
    """`--scene` and `--robot`, and with `planning` the maps' `--voxel-size` and the
    `--max-iterations` of the learning loop: the block `plan`, `simulate` and `serve` share."""
    p.add_argument("--scene", default=scene_default, help=scene_help)
    p.add_argument("--robot", default=None, help="robot name or URDF path (default: the scene's)")
    if not planning:
        return
    p.add_argument(
        "--voxel-size", type=voxel_size, default=None, help="0.005..1 m (default: the scene's)"
    )
    p.add_argument("--max-iterations", type=int_range(1, 1000, "max iterations"), default=10)


def add_obstacle_argument(p: argparse.ArgumentParser) -> None:
    """`--obstacle cx,cy,cz,sx,sy,sz[,yaw_deg]`, repeatable."""
    p.add_argument(
        "--obstacle",
        type=obstacle_box,
        action="append",
        metavar="cx,cy,cz,sx,sy,sz[,yaw_deg]",
        help="a virtual obstacle box (repeatable)",
    )


def add_gait_argument(p: argparse.ArgumentParser) -> None:
    """`--gait paper|crawl` (docs/robots.md: the crawl passes every rule on go1, go2, a1 so far)."""
    p.add_argument(
        "--gait",
        choices=("paper", "crawl"),  # planning.local_types.GAITS, not imported at start-up
        default="paper",
        help="the paper's gait (default) or a quasi-static crawl that keeps the robot balanced "
        "(every validator rule passes on go1, go2, a1; ~6x the planning time)",
    )


__all__ = [
    "SCENE_HELP",
    "add_gait_argument",
    "add_obstacle_argument",
    "add_scene_arguments",
    "int_range",
    "number",
    "obstacle_box",
    "voxel_size",
]
