"""Putting a file's geometry into the world frame, one documented order for meshes and scans.

A `[[mesh]]` or `[[scan]]` entry's coordinates go through, in this order:

1. the file's own scene graph (Collada / glTF node matrices; trimesh applies them), but not
   the file's declared unit or up axis, which many exporters get wrong (scene-info reports
   them);
2. `up_axis`: the rotation that turns the named file axis (±x, ±y, ±z) into world +z;
3. `scale`: a unit name or factors, per world axis after step 2;
4. `rpy_deg`: roll, pitch, yaw about fixed world x, then y, then z;
5. `position`: a translation in metres.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh

# Rotation (world <- file) that makes the named file axis world +z. "y" turns file +z into
# world -y (a right-handed quarter turn about x), as the y-up exporters (glTF, Blender's
# default Collada/OBJ) expect.
_UP_ROTATIONS = {
    "z": (0.0, (1.0, 0.0, 0.0)),
    "y": (math.pi / 2, (1.0, 0.0, 0.0)),
    "-y": (-math.pi / 2, (1.0, 0.0, 0.0)),
    "x": (-math.pi / 2, (0.0, 1.0, 0.0)),
    "-x": (math.pi / 2, (0.0, 1.0, 0.0)),
    "-z": (math.pi, (1.0, 0.0, 0.0)),
}


def up_axis_rotation(up_axis: str) -> np.ndarray:
    """4x4 rotation turning file axis `up_axis` ("z", "-y", ...) into world +z."""
    angle, axis = _UP_ROTATIONS[up_axis]
    m = trimesh.transformations.rotation_matrix(angle, axis)
    return np.round(m, 12)  # exact zeros and ones: axis swaps stay exact


def placement_matrix(entry: dict) -> np.ndarray:
    """The 4x4 world <- file transform of steps 2-5 for a validated mesh or scan entry."""
    scale = np.diag([*entry["scale"], 1.0])
    roll, pitch, yaw = (math.radians(a) for a in entry["rpy_deg"])
    rpy = trimesh.transformations.euler_matrix(roll, pitch, yaw, "sxyz")
    rpy[:3, 3] = entry["position"]
    return rpy @ scale @ up_axis_rotation(entry["up_axis"])


def apply(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """(N, 3) points through a 4x4 transform."""
    p = np.asarray(points, dtype=np.float64)
    return p @ matrix[:3, :3].T + matrix[:3, 3]


__all__ = ["apply", "placement_matrix", "up_axis_rotation"]
