"""Checks of what a user names, done before any heavy import or work: ports, output files,
URDF files. Each raises a HyperGuiderError with a one-line message, so a careless command
fails within a second instead of after seconds of loading (or with a C++ parser's noise)."""

from __future__ import annotations

import errno
import os
import socket
import xml.etree.ElementTree as ET
from pathlib import Path

from .errors import HyperGuiderError, RobotError

DEFAULT_PORT = 8080
"""The port `serve` tries first when none is asked for."""


class InputError(HyperGuiderError, ValueError):
    """A command-line value or file named by the user cannot be used."""


def check_port(host: str, port: int) -> None:
    """Raise InputError unless `port` is a valid TCP port that can be bound on `host` now."""
    if not 0 <= port <= 65535:
        raise InputError(f"port {port} is not a TCP port (0..65535; 0 picks a free one)")
    if port == 0:
        return
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise InputError(f"cannot serve on host {host!r}: {exc.strerror}") from None
    family, _, _, _, address = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(address)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise InputError(
                    f"port {port} on {host} is already in use; pick another with --port, "
                    "or leave --port out to take the next free one"
                ) from None
            raise InputError(f"cannot bind {host}:{port}: {exc.strerror}") from None


def pick_port(host: str, first: int = DEFAULT_PORT, tries: int = 50) -> int:
    """The first port from `first` on that can be bound on `host`."""
    for port in range(first, min(65536, first + tries)):
        try:
            check_port(host, port)
        except InputError:
            continue
        return port
    raise InputError(f"no free port on {host} in {first}..{first + tries - 1}; pass --port")


def check_output_file(path: str | os.PathLike[str], suffixes: tuple[str, ...]) -> Path:
    """An output file path with one of `suffixes` (e.g. ('.png',)) that is not a folder and
    whose folder exists or can be made; returns it."""
    out = Path(path).expanduser()
    if out.is_dir():
        raise InputError(f"{out} is a folder; name a file such as {out / ('out' + suffixes[0])}")
    if out.suffix.lower() not in suffixes:
        raise InputError(
            f"{out}: the file name must end in {' or '.join(suffixes)}, got {out.suffix or 'none'}"
        )
    parent = out.parent
    if parent.exists() and not parent.is_dir():
        raise InputError(f"{out}: {parent} is a file, not a folder")
    if parent.is_dir() and not os.access(parent, os.W_OK):
        raise InputError(f"{out}: the folder {parent} is not writable")
    return out


def check_session_target(path: str | os.PathLike[str]) -> tuple[Path, bool]:
    """A --session file: (path, whether it exists). A missing one is fine (a new session will
    be saved there) as long as its folder exists and it is not a folder itself."""
    p = Path(path).expanduser()
    if p.is_dir():
        raise InputError(f"{p} is a folder, not a session file")
    if not p.parent.is_dir():
        raise InputError(f"{p}: the folder {p.parent} does not exist")
    return p, p.is_file()


def looks_like_path(robot: str) -> bool:
    """Whether a --robot value names a file rather than a built-in robot."""
    return os.sep in robot or robot.lower().endswith((".urdf", ".xml")) or Path(robot).is_file()


def check_urdf(path: str | os.PathLike[str]) -> Path:
    """A readable XML file whose root is <robot>: checked in Python so that urdfdom's C++
    parser never prints its own errors before ours. Raises RobotError."""
    p = Path(path).expanduser()
    if not p.is_file():
        raise RobotError(f"no robot {str(path)!r}: not a built-in name nor a URDF file")
    try:
        root = ET.parse(p).getroot()
    except ET.ParseError as exc:
        raise RobotError(f"{p}: not a URDF file (not XML: {exc})") from None
    except OSError as exc:
        raise RobotError(f"{p}: cannot read it: {exc.strerror}") from None
    if root.tag != "robot":
        raise RobotError(f"{p}: not a URDF file (the root element is <{root.tag}>, not <robot>)")
    if not root.get("name"):
        raise RobotError(f"{p}: not a URDF file (<robot> has no name attribute)")
    if root.find("link") is None:
        raise RobotError(f"{p}: not a URDF file (<robot> has no <link>)")
    return p


__all__ = [
    "DEFAULT_PORT",
    "InputError",
    "check_output_file",
    "check_port",
    "check_session_target",
    "check_urdf",
    "looks_like_path",
    "pick_port",
]
