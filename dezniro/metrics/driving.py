"""Driving metrics, read from the base's logged pose only: heading, turns, yaw rate, stalls, first contact.

The heading is the base's yaw (from its quaternion), so a turn on the spot counts as a turn although the
path of its centre has no corner. A turn is a stretch of ticks turning one way faster than
``TURNING_RAD_S``; its sharpness is the heading change over the stretch. A stall is ``STALL_WINDOW_S`` in
which the base, not yet at the goal, moved less than ``STALL_DISTANCE_M``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

TURNING_RAD_S = 0.1  # about 6 °/s: slower heading changes are the controller's steering noise
SHARP_TURN_RAD = math.radians(30.0)  # the measure: turns sharper than 30°
STALL_WINDOW_S = 5.0
STALL_DISTANCE_M = 0.05


def yaw_of(quat_wxyz: NDArray[np.float64]) -> NDArray[np.float64]:
    """Yaw [rad] of each (w, x, y, z) quaternion, unwrapped along the log."""
    w, x, y, z = (np.asarray(quat_wxyz, dtype=float)[:, i] for i in range(4))
    return np.unwrap(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


@dataclass(frozen=True)
class Turns:
    """The turns of a drive: each one's heading change [rad] (signed, + counter-clockwise) and start time [s]."""

    change_rad: NDArray[np.float64]
    start_s: NDArray[np.float64]

    def sharper_than(self, angle_rad: float = SHARP_TURN_RAD) -> int:
        """How many turns changed the heading by more than ``angle_rad``."""
        return int(np.count_nonzero(np.abs(self.change_rad) > angle_rad))


def yaw_rate(time_s: NDArray[np.float64], yaw: NDArray[np.float64]) -> NDArray[np.float64]:
    """Yaw rate [rad/s] between consecutive samples (one fewer than the samples)."""
    dt = np.diff(time_s)
    return np.diff(yaw) / np.where(dt > 0, dt, np.inf)


def turns(time_s: NDArray[np.float64], yaw: NDArray[np.float64], turning_rad_s: float = TURNING_RAD_S) -> Turns:
    """Split the drive into turns: maximal runs of samples turning the same way faster than ``turning_rad_s``."""
    rate = yaw_rate(time_s, yaw)
    sign = np.where(rate > turning_rad_s, 1, np.where(rate < -turning_rad_s, -1, 0))
    edges = np.flatnonzero(np.diff(np.concatenate([[0], sign, [0]])))  # where the sign changes
    changes, starts = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        if sign[a] != 0:
            changes.append(yaw[b] - yaw[a])
            starts.append(time_s[a])
    return Turns(np.array(changes, dtype=float), np.array(starts, dtype=float))


@dataclass(frozen=True)
class Stall:
    """Where and when the base stopped making progress."""

    time_s: float
    x_m: float
    y_m: float


def first_stall(time_s: NDArray[np.float64], xy: NDArray[np.float64], at_goal: NDArray[np.bool_],
                window_s: float = STALL_WINDOW_S, distance_m: float = STALL_DISTANCE_M) -> Stall | None:
    """The first moment from which the base, not at the goal, stays within ``distance_m`` of where it was
    for ``window_s``; None if it never does (or reaches the goal first)."""
    if not len(time_s):
        return None
    reached = np.flatnonzero(at_goal)
    end = int(reached[0]) if reached.size else len(time_s)
    t, here = np.asarray(time_s[:end], dtype=float), np.arange(end)
    # Each moment's window opens at the first sample at most window_s before it (searchsorted, then corrected
    # by the very comparison a scan would make, so rounding cannot shift it).
    j = np.minimum(np.searchsorted(t, t - window_s, side="left"), here)
    while True:
        late = (j > 0) & (t - t[np.maximum(j - 1, 0)] <= window_s)
        early = t - t[j] > window_s
        if not (late.any() or early.any()):
            break
        j = j - late + early
    # Only a window whose two ends are within distance_m can be a stall: check those in order, in full.
    ends = np.linalg.norm(xy[:end] - xy[j], axis=1) < distance_m
    for i in np.flatnonzero((t - t[0] >= window_s) & ends) if end else ():
        k = int(j[i])
        span = xy[k : i + 1]
        if float(np.max(np.linalg.norm(span - span[0], axis=1))) < distance_m:
            return Stall(float(time_s[k]), float(xy[k, 0]), float(xy[k, 1]))
    return None
