"""Reading a `[[scan]]` source into points in the file's frame: which reader a file needs, the
keys only some formats take, and the one-line error when a reader's optional package is
missing.

PLY and XYZ-like text are read here through trimesh, LAS/LAZ through laspy; E57, PCD,
OctoMap and ROS 2 recordings each have their own module (`_scan_e57`, `_scan_pcd`,
`_scan_octomap`, `_scan_ros`), imported only when a scene names such a file, so that a plain
install (no `scan` extra) loads every other scene.
"""

from __future__ import annotations

import importlib
import io
from pathlib import Path
from types import ModuleType

import numpy as np
import trimesh

from hyperguider.scene._schema import Context

ROS_SUFFIXES = (".mcap", ".db3")
"""Single-file ROS 2 recordings; a bag folder (with metadata.yaml) is read too."""

_MODULES = {
    ".e57": "_scan_e57",
    ".pcd": "_scan_pcd",
    ".bt": "_scan_octomap",
    **{s: "_scan_ros" for s in ROS_SUFFIXES},
}
"""Suffix -> reader module of this package with `read(ctx, path, file, entry, voxel)`."""

SCAN_SUFFIXES = (".ply", ".xyz", ".csv", ".txt", ".pts", ".las", ".laz", *_MODULES)
"""Every file suffix a `[[scan]]` entry reads (and a ROS 2 bag folder)."""

ROS_KEYS = ("topic", "time", "frame")
"""Keys only a ROS 2 bag or MCAP source takes."""


def is_bag_folder(file: Path) -> bool:
    """A rosbag2 folder: its metadata.yaml names the storage files beside it."""
    return file.is_dir() and (file / "metadata.yaml").is_file()


def optional(ctx: Context, path: str, file: Path, module: str, what: str) -> ModuleType:
    """Import a package of the optional `scan` extra, or raise a one-line SceneError that
    names the key, the file, the package and how to install it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        name = module.split(".")[0]
        raise ctx.error(
            f"{path}.file",
            f"{file.name}: reading {what} needs the optional package {name!r}: "
            "pip install 'hyperguider[scan]'",
        ) from None


def read_cloud(
    ctx: Context, path: str, file: Path, e: dict, voxel: float
) -> tuple[np.ndarray, dict]:
    """(N, 3) points of a scan source in its own frame (an E57's scans already placed by
    their poses, a bag's clouds carried by /tf), and what scene-info reports about them.
    Raises SceneError naming the key at fault."""
    ros = file.suffix.lower() in ROS_SUFFIXES or is_bag_folder(file)
    if not ros:
        for key in ROS_KEYS:
            if e.get(key) is not None:
                raise ctx.error(
                    f"{path}.{key}", f"only a ROS 2 bag or MCAP file has {key}s; {file.name} is not"
                )
    name = "_scan_ros" if ros else _MODULES.get(file.suffix.lower())
    if name is not None:
        reader = importlib.import_module(f"hyperguider.scene.{name}")
        return reader.read(ctx, path, file, e, voxel)
    if file.is_dir():
        raise ctx.error(f"{path}.file", f"{file} is a folder without a ROS 2 bag's metadata.yaml")
    try:
        return read_points(file), {"format": file.suffix.lower().lstrip(".")}
    except ImportError as exc:
        raise ctx.error(f"{path}.file", f"{file.name}: {exc}") from None
    except Exception as exc:  # trimesh and laspy raise many kinds for unreadable files
        raise ctx.error(f"{path}.file", f"cannot read points from {file}: {one_line(exc)}") from exc


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (C++ readers write several)."""
    return " ".join(str(exc).split()) or type(exc).__name__


def read_points(file: Path) -> np.ndarray:
    """(N, 3) float64 points of a PLY, XYZ-like text or LAS/LAZ file (a mesh file's vertices
    count too)."""
    suffix = file.suffix.lower()
    if suffix in (".las", ".laz"):
        try:
            import laspy
        except ImportError as exc:  # the optional `scan` extra
            raise ImportError(
                "reading LAS/LAZ needs laspy and lazrs: pip install 'hyperguider[scan]'"
            ) from exc
        return np.asarray(laspy.read(file).xyz, dtype=np.float64)
    if suffix == ".ply":
        loaded = trimesh.load(file, process=False)
        return np.asarray(loaded.vertices, dtype=np.float64)
    # XYZ-like text: skip header lines that are not numbers; trimesh reads the first 3 columns.
    lines = file.read_bytes().splitlines()
    start = 0
    while start < len(lines) and not _numeric(lines[start]):
        start += 1
    body = b"\n".join(lines[start:])
    loaded = trimesh.load(io.BytesIO(body), file_type="xyz", process=False)
    return np.asarray(loaded.vertices, dtype=np.float64)


def _numeric(line: bytes) -> bool:
    fields = line.replace(b",", b" ").split()
    try:
        [float(f) for f in fields[:3]]
    except ValueError:
        return False
    return len(fields) >= 3


def quaternion_matrix(wxyz, translation) -> np.ndarray:
    """The 4x4 pose of a unit quaternion (w, x, y, z; normalised here) and a translation."""
    q = np.asarray(wxyz, dtype=np.float64)
    norm = np.linalg.norm(q)
    if not (np.all(np.isfinite(q)) and norm > 0):
        raise ValueError(f"rotation {tuple(q)} is not a quaternion")
    m = trimesh.transformations.quaternion_matrix(q / norm)
    m[:3, 3] = translation
    return m


__all__ = [
    "ROS_KEYS",
    "SCAN_SUFFIXES",
    "is_bag_folder",
    "one_line",
    "optional",
    "quaternion_matrix",
    "read_cloud",
    "read_points",
]
