"""OctoMap binary files (`.bt`, pyoctomap): the occupied leaves as points.

A `.bt` holds an octree of occupancy: a leaf is a cube of the map's resolution or, where eight
children agreed and were pruned, of a power of two times it. Each occupied leaf becomes points
at the centres of the scene voxels it covers (one point at its centre when it is no larger
than a scene voxel), so that the scan pipeline counts every voxel a large leaf fills and a
leaf's height is its centre's, the unbiased place of whatever the sensor saw inside it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hyperguider.scene._scan_formats import optional
from hyperguider.scene._schema import Context

MAX_POINTS = 50_000_000
"""Most points the occupied leaves may make (1.2 GB of float64): a larger map needs a
coarser scene voxel."""


def read(ctx: Context, path: str, file: Path, e: dict, voxel: float) -> tuple[np.ndarray, dict]:
    """Points filling the occupied leaves at the scene's voxel spacing."""
    pyoctomap = optional(ctx, path, file, "pyoctomap", "OctoMap")
    key = f"{path}.file"
    tree = pyoctomap.OcTree(0.1)  # the file sets its resolution
    if not tree.readBinary(str(file)):
        raise ctx.error(key, f"{file} is not a complete OctoMap binary (.bt) file")
    centres, sizes = [], []
    for leaf in tree.begin_leafs():
        if tree.isNodeOccupied(leaf.current_node):
            centres.append(leaf.getCoordinate())
            sizes.append(leaf.getSize())
    if not centres:
        raise ctx.error(key, f"OctoMap {file} has no occupied leaf")
    centres = np.asarray(centres, dtype=np.float64)
    sizes = np.asarray(sizes, dtype=np.float64)
    clouds, total = [], 0
    for size in np.unique(sizes):
        n = max(1, math.ceil(size / voxel - 1e-6))
        total += n**3 * int((sizes == size).sum())
        if total > MAX_POINTS:
            raise ctx.error(
                key,
                f"OctoMap {file}'s occupied leaves fill more than {MAX_POINTS:,} voxels of "
                f"{voxel:g} m; raise the scene's voxel_size",
            )
        d = ((np.arange(n) + 0.5) / n - 0.5) * size
        offsets = np.stack(np.meshgrid(d, d, d, indexing="ij"), axis=-1).reshape(-1, 3)
        clouds.append((centres[sizes == size][:, None] + offsets[None]).reshape(-1, 3))
    resolution = float(tree.getResolution())
    source = f"OctoMap at {resolution:g} m: {len(centres):,} occupied leaves"
    info = {"format": "octomap", "source": source, "resolution": resolution}
    return np.concatenate(clouds), {**info, "leaves": len(centres)}


__all__ = ["read"]
