"""Pure pursuit (Coulter 1992) for a differential-drive base following a polyline path.

Each tick: find the point of the path one lookahead distance L ahead of the closest point (where the path
crosses the circle of radius L, so the command is continuous in the pose); steer on the
arc through it, curvature κ = 2 sin(α) / L with α its bearing in the robot frame; command wheel speeds
ω_l,r = (v ∓ κ v b / 2) / r. Speed tapers to zero near the goal, and the robot turns on the spot first
when the lookahead point is far off its heading. Each wheel's command changes at most by its acceleration
limit times the time since the last command (as a diff-drive base controller ramps its commands): a step
from rest to cruise speed would spin the wheels on the floor, by an amount that depends on the timestep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.plan.paths import densify

CLOSEST_WINDOW = 200  # path points (10 m) searched for the closest one, from the last closest forwards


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
    max_wheel_accel_rad_s2: float | None = None  # None: the commands jump (Coulter's law alone)


class PurePursuit:
    """Reads the base's free joint pose from MjData and returns the two wheel speeds [rad/s]."""

    def __init__(self, path: NDArray[np.float64], params: PursuitParams, joint: str = "base") -> None:
        self.path = densify(np.asarray(path, dtype=float), 0.05)
        self._px, self._py = self.path[:, 0].copy(), self.path[:, 1].copy()
        self._z = self._px + 1j * self._py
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
        self._last, self._last_time = [0.0, 0.0], float(data.time)  # the base starts at rest

    def __call__(self, data: mujoco.MjData) -> list[float]:
        p = self.params
        px, py = self._px, self._py
        q = self._qpos[self._qadr : self._qadr + 7].tolist()
        x, y = q[0], q[1]
        w, qx, qy, qz = q[3:7]
        yaw = math.atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
        # Closest path point, searched forwards from the last one so the robot never skips back; then the first
        # path point one lookahead away, searched in a window from it first (the path is dense, so it is nearly
        # always there), then in the rest: the same point as searching the whole remainder at once. Distances
        # on the path as complex numbers, computed once for both windows: a third of the cost of the norms.
        k0, here = self._progress, complex(x, y)
        dist = np.abs(self._z[k0 : k0 + CLOSEST_WINDOW + self._window] - here)
        k = k0 + int(dist[:CLOSEST_WINDOW].argmin())
        self._progress = k
        to_goal = math.hypot(px[-1] - x, py[-1] - y)
        if to_goal <= p.goal_tolerance_m:
            return self.ramp([0.0, 0.0], data)
        beyond = np.flatnonzero(dist[k - k0 : k - k0 + self._window] >= p.lookahead_m)
        if not beyond.size and k + self._window < len(px):
            beyond = np.flatnonzero(np.abs(self._z[k:] - here) >= p.lookahead_m)
        if not beyond.size:
            tx, ty = float(px[-1]), float(py[-1])
        elif beyond[0] == 0:
            tx, ty = float(px[k]), float(py[k])
        else:  # where the path's segment into that point crosses the lookahead circle: continuous in the pose
            i = k + int(beyond[0])
            ax, ay = float(px[i - 1]), float(py[i - 1])
            ddx, ddy = float(px[i]) - ax, float(py[i]) - ay
            fx, fy = ax - x, ay - y
            dd, fd = ddx * ddx + ddy * ddy, fx * ddx + fy * ddy
            look2 = p.lookahead_m**2
            t = (-fd + math.sqrt(max(fd * fd - dd * (fx * fx + fy * fy - look2), 0.0))) / dd
            t = min(max(t, 0.0), 1.0)
            tx, ty = ax + t * ddx, ay + t * ddy
        alpha = math.atan2(ty - y, tx - x) - yaw
        alpha = math.atan2(math.sin(alpha), math.cos(alpha))
        speed = p.speed_m_s * min(1.0, to_goal / (2 * p.lookahead_m))
        if abs(alpha) > p.turn_in_place_rad:
            v, omega = 0.0, math.copysign(p.speed_m_s / p.lookahead_m, alpha)
        else:
            look = max(math.hypot(tx - x, ty - y), 1e-6)
            v = speed
            omega = v * 2 * math.sin(alpha) / look
        left = (v - omega * p.track_m / 2) / p.wheel_radius_m
        right = (v + omega * p.track_m / 2) / p.wheel_radius_m
        scale = max(1.0, abs(left) / p.max_wheel_rad_s, abs(right) / p.max_wheel_rad_s)
        return self.ramp([left / scale, right / scale], data)

    def ramp(self, command: list[float], data: mujoco.MjData) -> list[float]:
        """The command moved towards ``command`` by at most the wheels' acceleration limit since the last one."""
        limit = self.params.max_wheel_accel_rad_s2
        if limit is None:
            return command
        now = float(data.time)
        step = limit * (now - self._last_time)
        self._last = [last + min(max(c - last, -step), step) for c, last in zip(command, self._last)]
        self._last_time = now
        return self._last
