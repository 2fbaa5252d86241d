"""Pure pursuit (Coulter 1992) for a differential-drive base following a polyline path.

Each tick: find the point of the path one lookahead distance L ahead of the closest point (where the path
crosses the circle of radius L, so the command is continuous in the pose); steer on the
arc through it, curvature κ = 2 sin(α) / L with α its bearing in the robot frame; command wheel speeds
ω_l,r = (v ∓ κ v b / 2) / r. Speed tapers to zero near the goal, and the robot turns on the spot first
when the lookahead point is far off its heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.plan.paths import densify


@dataclass(frozen=True)
class PursuitParams:
    """Lookahead [m], cruise speed [m/s], goal tolerance [m], wheel radius and track [m], turn-in-place angle."""

    lookahead_m: float
    speed_m_s: float
    goal_tolerance_m: float
    wheel_radius_m: float
    track_m: float
    turn_in_place_rad: float = 1.0
    max_wheel_rad_s: float = 12.0


class PurePursuit:
    """Reads the base's free joint pose from MjData and returns the two wheel speeds [rad/s]."""

    def __init__(self, path: NDArray[np.float64], params: PursuitParams, joint: str = "base") -> None:
        self.path = densify(np.asarray(path, dtype=float), 0.05)
        self.params = params
        self._window = 2 * int(np.ceil(params.lookahead_m / 0.05)) + 50  # path points searched first
        self.joint = joint
        self._progress = 0

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, self.joint)
        if jid < 0:
            raise ValueError(f"no free joint named '{self.joint}'")
        self._qadr = int(model.jnt_qposadr[jid])
        self._qpos = data.qpos
        self._progress = 0

    def __call__(self, data: mujoco.MjData) -> list[float]:
        p = self.params
        q = self._qpos[self._qadr : self._qadr + 7]
        x, y = float(q[0]), float(q[1])
        w, qx, qy, qz = (float(v) for v in q[3:7])
        yaw = math.atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
        pos = np.array([x, y])
        # Closest path point, searched forwards from the last one so the robot never skips back.
        window = self.path[self._progress : self._progress + 200]
        self._progress += int(np.argmin(np.linalg.norm(window - pos, axis=1)))
        goal = self.path[-1]
        to_goal = float(np.linalg.norm(goal - pos))
        if to_goal <= p.goal_tolerance_m:
            return [0.0, 0.0]
        # The first path point one lookahead away, searched in a window first (the path is dense, so it is
        # nearly always there), then in the rest: the same point as searching the whole remainder at once.
        ahead = self.path[self._progress : self._progress + self._window]
        beyond = np.flatnonzero(np.linalg.norm(ahead - pos, axis=1) >= p.lookahead_m)
        if not beyond.size and self._progress + self._window < len(self.path):
            ahead = self.path[self._progress :]
            beyond = np.flatnonzero(np.linalg.norm(ahead - pos, axis=1) >= p.lookahead_m)
        if not beyond.size:
            target = goal
        elif beyond[0] == 0:
            target = ahead[0]
        else:  # where the path's segment into that point crosses the lookahead circle: continuous in the pose
            a, b = ahead[beyond[0] - 1], ahead[beyond[0]]
            d, f = b - a, a - pos
            dd, fd = float(d @ d), float(f @ d)
            s = (-fd + math.sqrt(max(fd * fd - dd * (float(f @ f) - p.lookahead_m**2), 0.0))) / dd
            target = a + min(max(s, 0.0), 1.0) * d
        alpha = math.atan2(target[1] - y, target[0] - x) - yaw
        alpha = math.atan2(math.sin(alpha), math.cos(alpha))
        speed = p.speed_m_s * min(1.0, to_goal / (2 * p.lookahead_m))
        if abs(alpha) > p.turn_in_place_rad:
            v, omega = 0.0, math.copysign(p.speed_m_s / p.lookahead_m, alpha)
        else:
            look = max(float(np.linalg.norm(target - pos)), 1e-6)
            v = speed
            omega = v * 2 * math.sin(alpha) / look
        left = (v - omega * p.track_m / 2) / p.wheel_radius_m
        right = (v + omega * p.track_m / 2) / p.wheel_radius_m
        scale = max(1.0, abs(left) / p.max_wheel_rad_s, abs(right) / p.max_wheel_rad_s)
        return [left / scale, right / scale]
