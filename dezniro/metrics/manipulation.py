"""Manipulation metrics, read from MuJoCo's contacts and an object's pose only.

A gripper holds the object when both its pads touch it; a lift is the object rising ``LIFT_M`` above where
it rested, ending at its next contact with the support (the table): a landing if a gripper holds it then,
a drop if none does. Every name (the object, its support, the grippers' pads, the target) comes from the
scenario and the robot description; the logger counts the contacts of each watched pair every tick.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dezniro.metrics.record import MetricsRecord, family

# Contact flicker: a hold, or the table support, may blink for a few ticks; shorter gaps do not count.
UNSUPPORTED_GRACE_S = 0.05
LIFT_M = 0.01  # the object counts as lifted once 1 cm above where it rested


@dataclass(frozen=True)
class Probes:
    """The names the metrics read: the object, what supports it, the floor, each gripper's pads, the arms."""

    object: str
    support: str
    floor: str
    grippers: Mapping[str, Sequence[str]]  # side -> its pad geoms

    def watch(self) -> dict[str, tuple[str, str]]:
        """Contact pairs to count, by key: ``<side>_pad<k>`` for each pad, object-support and object-floor."""
        out = {f"{side}_pad{k}": (pad, self.object) for side, pads in self.grippers.items()
               for k, pad in enumerate(pads)}
        out["object_support"] = (self.object, self.support)
        out["object_floor"] = (self.object, self.floor)
        return out


def debounce(flags: NDArray[np.bool_], ticks: int) -> NDArray[np.bool_]:
    """Fill gaps shorter than ``ticks`` in a boolean series (contact flicker)."""
    out = flags.copy()
    idx = np.flatnonzero(flags)
    for a, b in zip(idx[:-1], idx[1:]):
        if 1 < b - a <= ticks:
            out[a:b] = True
    return out


def held(arrays: Mapping[str, NDArray[Any]], probes: Probes, side: str) -> NDArray[np.bool_]:
    """Per tick: both of the side's pads touch the object (raw, not debounced)."""
    n = len(probes.grippers[side])
    flags = np.ones(len(arrays["time"]), dtype=bool)
    for k in range(n):
        flags &= arrays[f"contacts/{side}_pad{k}"] > 0
    return flags


@dataclass(frozen=True)
class Handover(MetricsRecord):
    """A pass between two grippers: how long both held the object [s], whether the second holds it at the end,
    and whether the first touched it after letting go (None: they never both held it)."""

    both_held_s: float
    holds_at_end: Mapping[str, bool] = family("{}_holds_at_end")
    touches_after_handover: Mapping[str, bool | None] = family("{}_touches_after_handover")


@dataclass(frozen=True)
class ObjectMotion(MetricsRecord):
    """Where the object ends against the target (on the table plane) [m], its tilt from upright, its lifts,
    landings (put down while held) and drops, the time it was neither held nor supported [s], whether it
    touched the floor, the run's duration [s], and the hand-over when two grippers take part."""

    brick_target_error_m: float
    brick_tilt_deg: float
    brick_upside_down: bool
    brick_final_z_m: float
    lifts: int
    landings: int
    drops: int
    unsupported_s: float
    brick_touched_floor: bool
    duration_s: float
    handover: Handover | None = None


def measure(arrays: Mapping[str, NDArray[Any]], probes: Probes, target_xy_m: Sequence[float],
            dt: float) -> ObjectMotion:
    """Where the object ends against the target, its lifts, landings and drops, and the hand-over."""
    grace = max(1, round(UNSUPPORTED_GRACE_S / dt))
    sides = list(probes.grippers)
    holds = {side: debounce(held(arrays, probes, side), grace) for side in sides}
    any_held = np.zeros(len(arrays["time"]), dtype=bool)
    for side in sides:
        any_held |= holds[side]
    on_support = debounce(arrays["contacts/object_support"] > 0, grace)
    pos = arrays[f"pos/{probes.object}"]
    lifts = landings = drops = 0
    lifted = False
    rest_z = float(pos[0, 2])
    for z, support, holding in zip(pos[:, 2], on_support, any_held):
        if not lifted and z > rest_z + LIFT_M:
            lifted, lifts = True, lifts + 1
        elif lifted and support:
            lifted = False
            landings += int(holding)
            drops += int(not holding)
            rest_z = float(z)
    unsupported = ~on_support & ~any_held
    w, x, y, z = arrays[f"quat/{probes.object}"][-1]
    up = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
    # Upright: the object's long (z) axis vertical, whichever end is down (the pass turns it end over end).
    tilt = math.degrees(math.acos(min(1.0, abs(float(up[2])))))
    handover = None
    if len(sides) == 2:
        first, second = sides
        both = holds[first] & holds[second]
        touches: bool | None = None
        if both.any():
            last_both = int(np.flatnonzero(both)[-1])
            touch = np.zeros(len(both), dtype=bool)
            for k in range(len(probes.grippers[first])):
                touch |= arrays[f"contacts/{first}_pad{k}"] > 0
            touches = bool(touch[last_both + grace + 1:].any())
        handover = Handover(float(both.sum() * dt), {second: bool(holds[second][-1])}, {first: touches})
    return ObjectMotion(
        brick_target_error_m=float(np.linalg.norm(pos[-1, :2] - np.asarray(target_xy_m, dtype=float))),
        brick_tilt_deg=tilt,
        brick_upside_down=bool(up[2] < 0),
        brick_final_z_m=float(pos[-1, 2]),
        lifts=lifts,
        landings=landings,
        drops=drops,
        unsupported_s=float(unsupported.sum() * dt),
        brick_touched_floor=bool((arrays["contacts/object_floor"] > 0).any()),
        duration_s=round(float(arrays["time"][-1]), 9),
        handover=handover,
    )
