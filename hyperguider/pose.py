"""A planar-heading pose: what an operator sets for start, goal and waypoints."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Pose:
    """Trunk position in world metres (z up) and heading about world z."""

    position: tuple[float, float, float]
    """World position (x, y, z) in metres."""
    yaw: float = 0.0
    """Heading about world z in radians."""

    def __post_init__(self) -> None:
        p = tuple(float(v) for v in np.asarray(self.position, dtype=float).reshape(-1))
        if len(p) != 3:
            raise ValueError(f"pose position needs 3 numbers, got {len(p)}")
        if not all(math.isfinite(v) for v in p) or not math.isfinite(float(self.yaw)):
            raise ValueError(f"pose must be finite, got position={p} yaw={self.yaw}")
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "yaw", float(self.yaw))

    @property
    def xyz(self) -> np.ndarray:
        return np.array(self.position, dtype=float)

    def rotation(self) -> np.ndarray:
        """3x3 rotation matrix of the heading."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
