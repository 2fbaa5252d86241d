"""A pose in the floor's plane (x, y, heading): where a table stands in the arena, where a base docks."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Pose2:
    """A pose in the floor's plane: position [m] and heading [rad] (about +z)."""

    x_m: float
    y_m: float
    yaw_rad: float

    def apply(self, xyz: NDArray[np.float64]) -> NDArray[np.float64]:
        """A point of this frame in the world [m]."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        x, y, z = (float(v) for v in xyz)
        return np.array([self.x_m + c * x - s * y, self.y_m + s * x + c * y, z])

    def rotation(self) -> NDArray[np.float64]:
        """This frame's axes in the world (3x3)."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def quat(self) -> list[float]:
        """This frame's orientation as a quaternion (w, x, y, z)."""
        return [math.cos(self.yaw_rad / 2), 0.0, 0.0, math.sin(self.yaw_rad / 2)]

    def compose(self, other: Pose2) -> Pose2:
        """``other`` (a pose in this frame) in the world."""
        x, y, _ = self.apply(np.array([other.x_m, other.y_m, 0.0]))
        return Pose2(float(x), float(y), self.yaw_rad + other.yaw_rad)
