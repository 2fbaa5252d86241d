"""ZYX Euler angles (yaw, pitch, roll about the moving frame) and rotation matrices, as the lab's Task A.

R = Rz(yaw) · Ry(pitch) · Rx(roll). The lab's code passes the angles as [roll, pitch, yaw]; scenario files
name them ``rpy`` in that order, roll first, and this module's functions take them by name.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> NDArray[np.float64]:
    """R = Rz(yaw) Ry(pitch) Rx(roll) [rad]."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def rpy_from_rotation(r: NDArray[np.float64]) -> tuple[float, float, float]:
    """(roll, pitch, yaw) [rad] of a rotation matrix; pitch in [-pi/2, pi/2]. At pitch = ±pi/2 (gimbal lock)
    roll is set to 0 and yaw carries the remaining rotation."""
    r = np.asarray(r, dtype=float)
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    if abs(r[2, 0]) < 1.0 - 1e-12:
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
    else:
        roll = 0.0
        yaw = math.atan2(-r[0, 1], r[1, 1])
    return roll, pitch, yaw
