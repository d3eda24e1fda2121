"""The quadrupeds shipped by example-robot-data: names, one-line descriptions, URDF paths.

example-robot-data 6.x installs files only (no Python module) under the cmeel prefix; URDFs name
meshes as `package://example-robot-data/robots/...`, so the prefix's `share` folder is the
package directory pinocchio needs."""

from __future__ import annotations

import importlib.metadata
from functools import cache
from pathlib import Path

from hyperguider.errors import RobotError

_ROBOTS: dict[str, tuple[str, str]] = {
    # name: (path under robots/, description)
    "go1": ("go1_description/urdf/go1.urdf", "Unitree Go1: 12 kg, 0.21 m thigh/calf"),
    "go2": ("go2_description/urdf/go2.urdf", "Unitree Go2: 15 kg, 0.21 m thigh/calf"),
    "a1": ("a1_description/urdf/a1.urdf", "Unitree A1: 12 kg, 0.20 m thigh/calf"),
    "b1": ("b1_description/urdf/b1.urdf", "Unitree B1: 50 kg industrial, 0.35 m thigh/calf"),
    "laikago": ("laikago_description/urdf/laikago.urdf", "Unitree Laikago: 22 kg, 0.25 m"),
    "solo12": (
        "solo_description/robots/solo12.urdf",
        "ODRI Solo-12 (open source): 2.5 kg, 0.16 m thigh/shank",
    ),
    "anymal_b": (
        "anymal_b_simple_description/robots/anymal.urdf",
        "ANYbotics ANYmal B (simplified): 30 kg, 0.25/0.32 m",
    ),
    "anymal_c": (
        "anymal_c_simple_description/urdf/anymal.urdf",
        "ANYbotics ANYmal C (simplified): 50 kg, 0.29/0.34 m",
    ),
    "hyq": ("hyq_description/robots/hyq_no_sensors.urdf", "IIT HyQ hydraulic: 90 kg, 0.35 m"),
}

DEFAULT_ROBOT = "go1"
"""The robot used when none is named (see docs/robots.md for why)."""


@cache
def package_share_dir() -> Path:
    """The `share` folder holding `example-robot-data/` (pinocchio's package directory)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise RobotError(
            "example-robot-data is not installed (pip install example-robot-data)"
        ) from exc
    share = Path(str(dist.locate_file("cmeel.prefix/share")))
    if not (share / "example-robot-data" / "robots").is_dir():
        raise RobotError(f"example-robot-data has no robots folder under {share}")
    return share


def list_robots() -> list[tuple[str, str]]:
    """(name, one-line description) of every built-in quadruped, in a stable order."""
    return [(name, desc) for name, (_, desc) in _ROBOTS.items()]


def urdf_path(name: str) -> Path:
    """The URDF file of a built-in robot; RobotError names the known robots if `name` is not one."""
    if name not in _ROBOTS:
        known = ", ".join(_ROBOTS)
        raise RobotError(f"unknown robot {name!r}; built-in robots are: {known}")
    path = package_share_dir() / "example-robot-data" / "robots" / _ROBOTS[name][0]
    if not path.is_file():
        raise RobotError(f"robot {name!r}: URDF missing at {path}")
    return path
