"""Cartesian references for a hand: straight moves with minimum-jerk timing (orientation slerped), circles,
holds. ``PoseTrajectory.at(t)`` gives the reference position [m], orientation (w, x, y, z) and linear
velocity [m/s] at any time; before the first piece it holds the start, after the last the end."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Vec = NDArray[np.float64]


def slerp(q0: Vec, q1: Vec, s: float) -> Vec:
    """Spherical linear interpolation of unit quaternions (w, x, y, z), s in [0, 1], the short way round:
    q(s) = [sin((1 − s) Ω) q0 + sin(s Ω) q1] / sin Ω with cos Ω = q0 · q1 (tested against scipy's Slerp;
    written out because scipy's costs ~0.4 ms a call, and the controller asks every tick)."""
    a, b = q0.tolist(), q1.tolist()  # four floats: plain arithmetic costs a third of numpy's per-call overhead
    d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
    if d < 0.0:
        b, d = [-c for c in b], -d
    if d > 1.0 - 1e-12:  # the same orientation: the straight blend is exact to rounding
        w0, w1 = 1.0 - s, s
    else:
        omega = math.acos(d)
        sin_omega = math.sin(omega)
        w0, w1 = math.sin((1.0 - s) * omega) / sin_omega, math.sin(s * omega) / sin_omega
    out = [w0 * x + w1 * y for x, y in zip(a, b)]
    norm = math.sqrt(sum(c * c for c in out))
    return np.array([c / norm for c in out])


def min_jerk(tau: float) -> tuple[float, float]:
    """The minimum-jerk profile s(τ) and ds/dτ for τ in [0, 1] (clamped)."""
    tau = min(1.0, max(0.0, tau))
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    return min(1.0, max(0.0, s)), 30 * tau**2 - 60 * tau**3 + 30 * tau**4  # s may round to 1 + 1 ulp


@dataclass(frozen=True)
class Line:
    """From (p0, q0) at t0 to (p1, q1) at t1 along a straight line, minimum-jerk in time."""

    t0: float
    t1: float
    p0: Vec
    p1: Vec
    q0: Vec
    q1: Vec

    def at(self, t: float) -> tuple[Vec, Vec, Vec]:
        T = self.t1 - self.t0
        s, ds = min_jerk((t - self.t0) / T)
        return self.p0 + (self.p1 - self.p0) * s, slerp(self.q0, self.q1, s), (self.p1 - self.p0) * ds / T


@dataclass(frozen=True)
class Circle:
    """``turns`` times round a horizontal circle of ``radius`` about ``centre``, from angle 0 (the point
    centre + [radius, 0, 0]) anticlockwise seen from above, minimum-jerk in the phase, at orientation q."""

    t0: float
    t1: float
    centre: Vec
    radius: float
    turns: float
    q: Vec

    def point(self, phi: float) -> Vec:
        return self.centre + self.radius * np.array([math.cos(phi), math.sin(phi), 0.0])

    def at(self, t: float) -> tuple[Vec, Vec, Vec]:
        T = self.t1 - self.t0
        s, ds = min_jerk((t - self.t0) / T)
        phi, dphi = 2 * math.pi * self.turns * s, 2 * math.pi * self.turns * ds / T
        v = self.radius * dphi * np.array([-math.sin(phi), math.cos(phi), 0.0])
        return self.point(phi), self.q.copy(), v


class PoseTrajectory:
    """Pieces one after another in time; holds the start before the first and the end after the last."""

    def __init__(self, p_start: Vec, q_start: Vec) -> None:
        self.pieces: list[Line | Circle] = []
        self._p, self._q, self._t = np.asarray(p_start, dtype=float), np.asarray(q_start, dtype=float), 0.0
        self.p_start, self.q_start = self._p.copy(), self._q.copy()

    @property
    def end_s(self) -> float:
        """When the last piece ends [s]."""
        return self._t

    def move(self, p: Vec, q: Vec, duration_s: float) -> PoseTrajectory:
        """A straight move from where the trajectory is to (p, q)."""
        p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
        if float(np.dot(q, self._q)) < 0:
            q = -q  # the short way round
        self.pieces.append(Line(self._t, self._t + duration_s, self._p, p, self._q, q))
        self._p, self._q, self._t = p, q, self._t + duration_s
        return self

    def wait(self, duration_s: float) -> PoseTrajectory:
        """Hold where the trajectory is."""
        return self.move(self._p, self._q, duration_s)

    def circle(self, centre: Vec, radius_m: float, turns: float, duration_s: float) -> PoseTrajectory:
        """Round a horizontal circle starting (and, for whole turns, ending) where the trajectory is, which must
        be centre + [radius, 0, 0]."""
        piece = Circle(self._t, self._t + duration_s, np.asarray(centre, dtype=float), radius_m, turns, self._q)
        self.pieces.append(piece)
        self._p, self._t = piece.point(2 * math.pi * turns), self._t + duration_s
        return self

    def at(self, t: float) -> tuple[Vec, Vec, Vec]:
        """Reference position [m], orientation (w, x, y, z) and linear velocity [m/s] at t."""
        if not self.pieces or t < self.pieces[0].t0:
            return self.p_start.copy(), self.q_start.copy(), np.zeros(3)
        for piece in self.pieces:
            if t <= piece.t1:
                return piece.at(t)
        return self._p.copy(), self._q.copy(), np.zeros(3)

    def phase(self, t: float) -> int:
        """The index of the piece at t (-1 before the first, len(pieces) after the last)."""
        if not self.pieces or t < self.pieces[0].t0:
            return -1
        for k, piece in enumerate(self.pieces):
            if t <= piece.t1:
                return k
        return len(self.pieces)
