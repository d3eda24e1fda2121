"""The voxel grid geometry shared by every map: where voxel (i, j, k) sits in the world."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GridSpec:
    """An axis-aligned regular grid; voxel (i, j, k) spans origin + [i, i+1) * voxel_size, etc."""

    origin: tuple[float, float, float]
    """World coordinates of the minimum corner of voxel (0, 0, 0)."""
    voxel_size: float
    """Edge length of a voxel in metres."""
    shape: tuple[int, int, int]
    """Number of voxels along x, y, z."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "origin", tuple(float(v) for v in self.origin))
        object.__setattr__(self, "shape", tuple(int(v) for v in self.shape))
        object.__setattr__(self, "voxel_size", float(self.voxel_size))
        if not (np.isfinite(self.voxel_size) and self.voxel_size > 0):
            raise ValueError(f"voxel_size must be a positive number, got {self.voxel_size}")
        if len(self.shape) != 3 or min(self.shape) < 1:
            raise ValueError(f"grid shape must be three positive ints, got {self.shape}")

    @classmethod
    def covering(
        cls, lower: np.ndarray, upper: np.ndarray, voxel_size: float, pad: int = 1
    ) -> GridSpec:
        """The grid of `voxel_size` aligned to multiples of it that covers [lower, upper]."""
        lower = np.floor(np.asarray(lower, float) / voxel_size) - pad
        upper = np.ceil(np.asarray(upper, float) / voxel_size) + pad
        shape = np.maximum(upper - lower, 1).astype(int)
        return cls(tuple(lower * voxel_size), voxel_size, tuple(shape))

    @property
    def origin_array(self) -> np.ndarray:
        return np.asarray(self.origin, dtype=float)

    @property
    def upper(self) -> np.ndarray:
        """World coordinates of the maximum corner of the grid."""
        return self.origin_array + np.asarray(self.shape) * self.voxel_size

    def world_to_index(self, points: np.ndarray) -> np.ndarray:
        """Integer voxel indices (…, 3) of world points (…, 3); may be out of bounds."""
        p = np.asarray(points, dtype=float)
        return np.floor((p - self.origin_array) / self.voxel_size).astype(np.int64)

    def index_to_world(self, index: np.ndarray) -> np.ndarray:
        """World coordinates (…, 3) of the centres of voxels (…, 3)."""
        idx = np.asarray(index, dtype=float)
        return self.origin_array + (idx + 0.5) * self.voxel_size

    def contains(self, index: np.ndarray) -> np.ndarray:
        """Whether each index (…, 3) lies inside the grid."""
        idx = np.asarray(index)
        return np.all((idx >= 0) & (idx < np.asarray(self.shape)), axis=-1)
