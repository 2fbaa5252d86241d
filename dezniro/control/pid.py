"""Joint PID control with integral anti-windup and torque saturation, as the model lab teaches it.

Written on plain Python floats: for a 3-joint arm, numpy's per-call overhead costs more than the
arithmetic (measured: a numpy PID on 3-element arrays costs more than one ``mj_step`` of the arm).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any
from dataclasses import dataclass

# The largest gains a scenario may set. The lab's strongest joint motor gives 1000 N·m, so a gain of 1e6
# saturates it at 1 mrad (Kp), 1 mrad/s (Kd) or 1 mrad·s (Ki) of error: anything larger is a typo, not a gain.
MAX_KP = 1e6  # N·m/rad
MAX_KI = 1e6  # N·m/(rad·s)
MAX_KD = 1e6  # N·m·s/rad


def pid_torque(kp: Any, ki: Any, kd: Any, error: Any, integral: Any, error_rate: Any) -> Any:
    """The lab's PID law per joint, τ = Kp e + Ki ∫e dt + Kd ė (numbers or numpy arrays, element by element).
    ``JointPid`` is the same law on plain floats, with anti-windup and the motors' saturation (a test checks
    the two agree); this is the form the exercise (``examples/model``) asks for."""
    return kp * error + ki * integral + kd * error_rate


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
        # One tuple per joint, iterated with zip: the cheapest loop CPython offers for a handful of joints.
        self._joints = [
            (float(kp), float(ki), float(kd), float(ilim), float(tlim), j)
            for j, (kp, ki, kd, ilim, tlim) in enumerate(
                zip(gains.kp, gains.ki, gains.kd, gains.integral_limit, torque_limit)
            )
        ]
        self._pd = [(float(kp), float(kd), float(tlim)) for kp, kd, tlim in zip(gains.kp, gains.kd, torque_limit)]
        self._dt = dt_s
        self._uses_integral = any(ki != 0.0 for ki in gains.ki)
        self.integral = [0.0] * n

    def reset(self) -> None:
        """Forget the integral."""
        self.integral = [0.0] * len(self._joints)

    def __call__(
        self, q: list[float], qd: list[float], q_ref: list[float], qd_ref: list[float], tau_ff: list[float] | None
    ) -> list[float]:
        """One control tick: torques [N·m] from measured and reference joint states."""
        if tau_ff is None and not self._uses_integral:
            # PD fast path (the lab's gains all have Ki = 0): no integral bookkeeping per joint.
            out = []
            for (kp, kd, lim), qj, vj, rj, rvj in zip(self._pd, q, qd, q_ref, qd_ref):
                u = kp * (rj - qj) + kd * (rvj - vj)
                out.append(lim if u > lim else (-lim if u < -lim else u))
            return out
        integral = self.integral
        dt = self._dt
        out = [0.0] * len(self._joints)
        for kp, ki, kd, ilim, lim, j in self._joints:
            e = q_ref[j] - q[j]
            u = kp * e + ki * integral[j] + kd * (qd_ref[j] - qd[j])
            if tau_ff is not None:
                u += tau_ff[j]
            saturated = 1 if u > lim else (-1 if u < -lim else 0)
            if saturated:
                u = lim * saturated
            if ki != 0.0 and not saturated * e > 0:
                i = integral[j] + e * dt
                integral[j] = ilim if i > ilim else (-ilim if i < -ilim else i)
            out[j] = u
        return out
