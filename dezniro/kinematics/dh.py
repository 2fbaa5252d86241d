"""Denavit-Hartenberg kinematics, modified (Craig) convention, as the model lab teaches it.

A DH table has one row per link, ``(d, theta, a, alpha, kind)``. In Craig's convention the ``a`` and
``alpha`` of row *i* describe the link *before* joint *i*, so the transform of row *i* is::

    T_{i-1,i} = Rx(alpha) · Tx(a) · Rz(theta) · Tz(d)

``kind`` is ``"r"`` (revolute: the joint variable adds to theta), ``"p"`` (prismatic: it adds to d) or
``"f"`` (fixed: no joint variable).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

JointKind = Literal["r", "p", "f"]


@dataclass(frozen=True)
class DHRow:
    """One row of a modified DH table: lengths in metres, angles in radians."""

    d: float  # [m] offset along z_i
    theta: float  # [rad] rotation about z_i (a revolute joint's variable adds to it)
    a: float  # [m] length along x_{i-1}
    alpha: float  # [rad] twist about x_{i-1}
    kind: JointKind = "r"


def dh_matrix(d: float, theta: float, a: float, alpha: float) -> NDArray[np.float64]:
    """The 4x4 homogeneous transform of one modified-DH row: Rx(alpha) Tx(a) Rz(theta) Tz(d)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st, 0.0, a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def forward_kinematics(table: Sequence[DHRow], q: Sequence[float]) -> NDArray[np.float64]:
    """World transform of the last frame: the chain product of every row's DH matrix.

    Args:
        table: DH rows from the base outwards.
        q: one joint variable per non-fixed row, in order ([rad] revolute, [m] prismatic).

    Returns:
        The 4x4 homogeneous transform of the last frame in the base frame.
    """
    return frames(table, q)[-1]


def frames(table: Sequence[DHRow], q: Sequence[float]) -> list[NDArray[np.float64]]:
    """The base-frame transform of every frame of the chain, one per row."""
    n_joints = sum(1 for row in table if row.kind != "f")
    if len(q) != n_joints:
        raise ValueError(f"the DH table has {n_joints} joints, got {len(q)} joint values")
    out = []
    t = np.eye(4)
    k = 0
    for row in table:
        d, theta = row.d, row.theta
        if row.kind == "r":
            theta += q[k]
            k += 1
        elif row.kind == "p":
            d += q[k]
            k += 1
        t = t @ dh_matrix(d, theta, row.a, row.alpha)
        out.append(t)
    return out


def dh_matrix_standard(theta: float, d: float, a: float, alpha: float) -> NDArray[np.float64]:
    """The 4x4 transform of one *standard* DH row (Baxter's convention): Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
