"""`load_robot`: a built-in quadruped by name or any URDF, built once and shared."""

from __future__ import annotations

import os
import threading
from pathlib import Path

from hyperguider.errors import RobotError
from hyperguider.robot._catalog import _ROBOTS, urdf_path
from hyperguider.robot._model import Quadruped

_CACHE: dict[Path, Quadruped] = {}
_CACHE_LOCK = threading.Lock()


def load_robot(name_or_path: str | os.PathLike[str]) -> Quadruped:
    """A built-in robot by name (see `list_robots`) or any quadruped URDF file, built once per
    resolved path and shared afterwards (it is never mutated)."""
    text = os.fspath(name_or_path)
    if isinstance(name_or_path, str) and text in _ROBOTS:
        path, name = urdf_path(text), text
    else:
        path = Path(text).expanduser()
        if not path.is_file():
            known = ", ".join(_ROBOTS)
            raise RobotError(f"no robot {text!r}: not a built-in name ({known}) nor a URDF file")
        name = next((n for n in _ROBOTS if urdf_path(n) == path.resolve()), path.stem)
    path = path.resolve()
    with _CACHE_LOCK:
        robot = _CACHE.get(path)
        if robot is None:
            robot = _CACHE[path] = Quadruped(path, name)
        return robot
