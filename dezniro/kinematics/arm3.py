"""Kinematics of the 3-link arm (l0 = l1 = l2 = 1 m), as the model lab derives them.

Joint q0 yaws the base column about z, q1 and q2 pitch the two links (positive raises them). With
s = l1 cos q1 + l2 cos(q1 + q2) the horizontal reach, the end effector is at::

    x = cos q0 · (l1 cos q1 + l2 cos(q1 + q2))      # the lab report prints l2 for l1 in the first term
    y = sin q0 · (l1 cos q1 + l2 cos(q1 + q2))
    z = l0 + l1 sin q1 + l2 sin(q1 + q2)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dezniro.errors import UnreachablePose
from dezniro.kinematics.dh import DHRow, forward_kinematics

L0_M = 1.0  # base column height, from the lab sheet
L1_M = 1.0  # first link, from the lab sheet
L2_M = 1.0  # second link, from the lab sheet

# Tolerance for targets on the workspace shell: a target within this of r_max or r_min is reachable
# (the lab's targets [2, 0, 1] and [0, 0, 3] lie exactly on r_max).
SHELL_TOLERANCE_M = 1e-9


@dataclass(frozen=True)
class Arm3:
    """Link lengths of the arm [m]."""

    l0: float = L0_M
    l1: float = L1_M
    l2: float = L2_M

    def dh_table(self) -> tuple[DHRow, ...]:
        """The lab's modified-DH table, rows [d, theta, a, alpha]; the last row is the fixed tool frame."""
        return (
            DHRow(d=self.l0, theta=0.0, a=0.0, alpha=0.0, kind="r"),
            DHRow(d=0.0, theta=0.0, a=0.0, alpha=math.pi / 2, kind="r"),
            DHRow(d=0.0, theta=0.0, a=self.l1, alpha=0.0, kind="r"),
            DHRow(d=0.0, theta=0.0, a=self.l2, alpha=0.0, kind="f"),
        )

    @property
    def shoulder(self) -> NDArray[np.float64]:
        """Centre of the workspace shell [m]."""
        return np.array([0.0, 0.0, self.l0])

    @property
    def r_min(self) -> float:
        """Inner radius of the workspace shell [m]."""
        return abs(self.l1 - self.l2)

    @property
    def r_max(self) -> float:
        """Outer radius of the workspace shell [m]."""
        return self.l1 + self.l2

    def fk_dh(self, q: Sequence[float]) -> NDArray[np.float64]:
        """End-effector position [m] from the chain product of DH matrices."""
        return forward_kinematics(self.dh_table(), q)[:3, 3]

    def fk(self, q: Sequence[float]) -> NDArray[np.float64]:
        """End-effector position [m] from the closed-form expressions above."""
        q0, q1, q2 = q
        s = self.l1 * math.cos(q1) + self.l2 * math.cos(q1 + q2)
        return np.array(
            [math.cos(q0) * s, math.sin(q0) * s, self.l0 + self.l1 * math.sin(q1) + self.l2 * math.sin(q1 + q2)]
        )

    def fk_many(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """End-effector positions [m] of many configurations at once, q of shape (n, 3)."""
        q0, q1, q2 = np.asarray(q, dtype=float).T
        s = self.l1 * np.cos(q1) + self.l2 * np.cos(q1 + q2)
        return np.column_stack([np.cos(q0) * s, np.sin(q0) * s, self.l0 + self.l1 * np.sin(q1) + self.l2 * np.sin(q1 + q2)])

    def in_workspace(self, xyz: Sequence[float]) -> bool:
        """True if the point lies in the shell r_min <= |xyz - shoulder| <= r_max."""
        r = float(np.linalg.norm(np.asarray(xyz, dtype=float) - self.shoulder))
        return self.r_min - SHELL_TOLERANCE_M <= r <= self.r_max + SHELL_TOLERANCE_M

    def ik(self, xyz: Sequence[float], q0_on_axis: float = 0.0) -> list[NDArray[np.float64]]:
        """Every joint solution that puts the end effector at ``xyz``.

        Up to four: elbow up and elbow down, each for q0 and for q0 + pi (reaching over the top). On the
        workspace shell elbow up and down coincide and are returned once. On the z axis q0 is free; it is
        set to ``q0_on_axis``.

        Raises:
            UnreachablePose: the target lies outside the workspace shell.
        """
        x, y, z = (float(v) for v in xyz)
        if not self.in_workspace((x, y, z)):
            r = float(np.linalg.norm(np.array([x, y, z]) - self.shoulder))
            raise UnreachablePose(
                f"target [{x:g}, {y:g}, {z:g}] m is {r:.4f} m from the shoulder (0, 0, {self.l0:g}); "
                f"the workspace is the shell r_min = {self.r_min:g} m to r_max = {self.r_max:g} m"
            )
        rho = math.hypot(x, y)
        h = z - self.l0
        on_axis = rho < 1e-12
        q0 = q0_on_axis if on_axis else math.atan2(y, x)
        cos_q2 = (rho * rho + h * h - self.l1**2 - self.l2**2) / (2 * self.l1 * self.l2)
        q2_abs = math.acos(min(1.0, max(-1.0, cos_q2)))
        elbows = [q2_abs] if q2_abs < 1e-12 or math.pi - q2_abs < 1e-12 else [q2_abs, -q2_abs]
        solutions = []
        for base, reach in ((q0, rho), (q0 + math.pi, -rho)):
            for q2 in elbows:
                q1 = math.atan2(h, reach) - math.atan2(self.l2 * math.sin(q2), self.l1 + self.l2 * math.cos(q2))
                solutions.append(np.array([_wrap(base), _wrap(q1), _wrap(q2)]))
        return solutions

    def jacobian(self, q: Sequence[float]) -> NDArray[np.float64]:
        """The analytic 3x3 position Jacobian d(xyz)/dq [m/rad]."""
        q0, q1, q2 = q
        c0, s0 = math.cos(q0), math.sin(q0)
        s = self.l1 * math.cos(q1) + self.l2 * math.cos(q1 + q2)
        ds1 = -self.l1 * math.sin(q1) - self.l2 * math.sin(q1 + q2)
        ds2 = -self.l2 * math.sin(q1 + q2)
        dz1 = self.l1 * math.cos(q1) + self.l2 * math.cos(q1 + q2)
        dz2 = self.l2 * math.cos(q1 + q2)
        return np.array(
            [
                [-s0 * s, c0 * ds1, c0 * ds2],
                [c0 * s, s0 * ds1, s0 * ds2],
                [0.0, dz1, dz2],
            ]
        )


def _wrap(angle: float) -> float:
    """Wrap an angle to (-pi, pi] [rad]."""
    wrapped = math.remainder(angle, 2 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped
