"""Joint PID control with integral anti-windup and torque saturation, as the model lab teaches it.

Written on plain Python floats: for a 3-joint arm, numpy's per-call overhead costs more than the
arithmetic (measured: a numpy PID on 3-element arrays costs more than one ``mj_step`` of the arm).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class PidGains:
    """Per-joint gains: kp [N·m/rad], ki [N·m/(rad·s)], kd [N·m·s/rad], integral clamp [rad·s]."""

    kp: tuple[float, ...]
    ki: tuple[float, ...]
    kd: tuple[float, ...]
    integral_limit: tuple[float, ...]


class JointPid:
    """tau = Kp e + Ki ∫e dt + Kd ė (+ feedforward), clamped to the motor's torque limits.

    The derivative acts on the error, ė = q̇_ref − q̇, using the measured joint velocity rather than a
    differenced position, so there is no derivative kick from noise. Anti-windup is two-fold: the integral
    is clamped to ±integral_limit, and it stops integrating while the output is saturated in the direction
    that would grow it (conditional integration).
    """

    def __init__(self, gains: PidGains, torque_limit: Sequence[float], dt_s: float) -> None:
        n = len(gains.kp)
        if not (len(gains.ki) == len(gains.kd) == len(gains.integral_limit) == len(torque_limit) == n):
            raise ValueError("every gain vector and the torque limits must have one entry per joint")
        self._kp = list(gains.kp)
        self._ki = list(gains.ki)
        self._kd = list(gains.kd)
        self._ilim = list(gains.integral_limit)
        self._tlim = [float(v) for v in torque_limit]
        self._dt = dt_s
        self._n = range(n)
        self.integral = [0.0] * n

    def reset(self) -> None:
        """Forget the integral."""
        self.integral = [0.0] * len(self._kp)

    def __call__(
        self, q: list[float], qd: list[float], q_ref: list[float], qd_ref: list[float], tau_ff: list[float] | None
    ) -> list[float]:
        """One control tick: torques [N·m] from measured and reference joint states."""
        out = [0.0] * len(self._kp)
        integral = self.integral
        for j in self._n:
            e = q_ref[j] - q[j]
            u = self._kp[j] * e + self._ki[j] * integral[j] + self._kd[j] * (qd_ref[j] - qd[j])
            if tau_ff is not None:
                u += tau_ff[j]
            lim = self._tlim[j]
            if u > lim:
                u = lim
                saturated = 1
            elif u < -lim:
                u = -lim
                saturated = -1
            else:
                saturated = 0
            if self._ki[j] != 0.0 and not (saturated * e > 0):
                i = integral[j] + e * self._dt
                ilim = self._ilim[j]
                integral[j] = ilim if i > ilim else (-ilim if i < -ilim else i)
            out[j] = u
        return out
