"""Minimum-jerk joint trajectories (Flash & Hogan 1985): zero velocity and acceleration at both ends."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


def minimum_jerk(
    q_start: NDArray[np.float64], q_end: NDArray[np.float64], duration_s: float, t: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Position, velocity and acceleration of a minimum-jerk move at times ``t`` (clamped to the move).

    Args:
        q_start: start configuration, shape (n,) [rad].
        q_end: end configuration, shape (n,) [rad].
        duration_s: move duration [s], > 0.
        t: times since the move started, shape (k,) [s].

    Returns:
        (q, qd, qdd), each of shape (k, n) [rad, rad/s, rad/s²].
    """
    tau = np.clip(np.asarray(t, dtype=float) / duration_s, 0.0, 1.0)[:, None]
    inside = ((t >= 0.0) & (t <= duration_s))[:, None]
    delta = (q_end - q_start)[None, :]
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration_s
    dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / duration_s**2
    return q_start + s * delta, ds * delta * inside, dds * delta * inside


@dataclass(frozen=True)
class Segment:
    """A move to ``q_goal`` lasting ``move_s``, then a hold lasting ``hold_s``."""

    q_goal: NDArray[np.float64]  # [rad]
    move_s: float  # [s]; 0 means a step change
    hold_s: float  # [s]


def piecewise_reference(
    q_home: NDArray[np.float64], segments: list[Segment], t: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The reference (q, qd, qdd) at times ``t`` of a sequence of moves and holds starting at ``q_home``.

    After the last segment the reference holds its goal.
    """
    n = len(q_home)
    q = np.tile(q_home, (len(t), 1)).astype(float)
    qd = np.zeros((len(t), n))
    qdd = np.zeros((len(t), n))
    start_t = 0.0
    q_from = np.asarray(q_home, dtype=float)
    for seg in segments:
        after = t >= start_t
        if seg.move_s > 0:
            pq, pqd, pqdd = minimum_jerk(q_from, seg.q_goal, seg.move_s, t[after] - start_t)
            q[after], qd[after], qdd[after] = pq, pqd, pqdd
        else:
            q[after] = seg.q_goal
            qd[after] = 0.0
            qdd[after] = 0.0
        start_t += seg.move_s + seg.hold_s
        q_from = seg.q_goal
    return q, qd, qdd
