"""PCD, the Point Cloud Library's format: ascii, binary and binary_compressed (pypcd4).

A PCD's VIEWPOINT (tx ty tz qw qx qy qz) is the sensor's pose; PCL's viewer draws the points
through it, so it is applied here too (it is the identity in most files, as mapping stacks
write their maps in the map frame).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hyperguider.scene._placement import apply
from hyperguider.scene._scan_formats import one_line, optional, quaternion_matrix
from hyperguider.scene._schema import Context

_IDENTITY = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)


def read(ctx: Context, path: str, file: Path, e: dict, voxel: float) -> tuple[np.ndarray, dict]:
    """The x, y, z fields of every point, through the file's viewpoint."""
    pypcd4 = optional(ctx, path, file, "pypcd4", "PCD")
    key = f"{path}.file"
    try:
        cloud = pypcd4.PointCloud.from_path(file)
    except Exception as exc:  # pypcd4 raises ValueError, KeyError, pydantic errors...
        raise ctx.error(key, f"cannot read PCD {file}: {one_line(exc)}") from exc
    meta = cloud.metadata
    missing = [a for a in "xyz" if a not in meta.fields]
    if missing:
        raise ctx.error(
            key, f"PCD {file} has no field {missing[0]!r} (fields: {', '.join(meta.fields)})"
        )
    xyz = np.asarray(cloud.numpy(("x", "y", "z")), dtype=np.float64).reshape(-1, 3)
    if len(xyz) != meta.points:
        raise ctx.error(
            key, f"PCD {file} holds {len(xyz)} of the {meta.points} points its header declares"
        )
    view = tuple(float(v) for v in meta.viewpoint)
    if len(view) != 7:
        raise ctx.error(key, f"PCD {file}: VIEWPOINT needs 7 numbers, got {len(view)}")
    posed = not np.allclose(view, _IDENTITY)
    if posed:
        try:
            xyz = apply(xyz, quaternion_matrix(view[3:], view[:3]))
        except ValueError as exc:
            raise ctx.error(key, f"PCD {file}: VIEWPOINT {exc}") from None
    encoding = getattr(meta.data, "value", str(meta.data))
    source = f"PCD ({encoding}), viewpoint {'applied' if posed else 'identity'}"
    return xyz, {"format": "pcd", "source": source, "encoding": encoding, "viewpoint": view}


__all__ = ["read"]
