"""Step-response measures of one joint, and a verdict from them.

Definitions (after Ogata, Modern Control Engineering, ch. 5) taken against the *final value* y_f (the
mean over the last 5 % of the window), so a gravity droop shows as steady-state error rather than as a
response that never settles; percentages are of the commanded step |target − y0|, so a joint that barely
moves does not produce a huge overshoot from a tiny denominator:

- overshoot [%]: (peak beyond y_f, in the direction of motion) / |target − y0| · 100
- rise time [s]: from 10 % to 90 % of the way from y0 to y_f (None if y_f is under 10 % of the step)
- settling time [s] (2 %): the last time the response is outside y_f ± 2 % of |target − y0|
- steady-state error [rad]: target − y_f
- ITAE [rad·s²]: ∫ t · |target − y(t)| dt
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

SETTLING_BAND = 0.02  # 2 % settling time
FINAL_FRACTION = 0.05  # the final value is the mean over this last fraction of the window

# Verdict thresholds on percent overshoot.
OVERDAMPED_MAX_PCT = 0.5
WELL_DAMPED_MAX_PCT = 5.0
UNDERDAMPED_MAX_PCT = 25.0
# A steady-state error above this fraction of the step is called out in the verdict.
SSE_FRACTION = 0.02
# Still moving: the last 10 % of the window leaves the settling band.
STILL_MOVING_FRACTION = 0.10


@dataclass(frozen=True)
class StepResponse:
    """The measures of one joint's step response; None where undefined (the response never got there)."""

    step_rad: float
    final_rad: float
    overshoot_pct: float | None
    rise_time_s: float | None
    settling_time_s: float | None
    steady_state_error_rad: float
    itae_rad_s2: float
    settled: bool
    tail_swing: float = 0.0  # peak-to-peak motion over the last 10 % of the window, in units of the step

    def verdict(self) -> str:
        """A short classification from the measures alone."""
        if not math.isfinite(self.final_rad) or self.overshoot_pct is None:
            return "no step"
        if not self.settled and self.tail_swing > 2 * SETTLING_BAND:
            return "oscillatory, not settled (sustained oscillation)"
        if self.rise_time_s is None:
            return "does not respond"
        os_ = self.overshoot_pct
        if os_ > UNDERDAMPED_MAX_PCT:
            label = "oscillatory"
        elif os_ > WELL_DAMPED_MAX_PCT:
            label = "underdamped"
        elif os_ > OVERDAMPED_MAX_PCT:
            label = "well damped"
        else:
            label = "overdamped"
        if not self.settled:
            label += ", not settled"
        if abs(self.steady_state_error_rad) > SSE_FRACTION * abs(self.step_rad):
            pct = 100 * abs(self.steady_state_error_rad) / abs(self.step_rad)
            label += f", {pct:.0f}% steady-state error"
        return label


def measure(t: NDArray[np.float64], y: NDArray[np.float64], target: float) -> StepResponse:
    """Measure a step response sampled at times ``t`` (starting at the step) towards ``target``."""
    t = np.asarray(t, dtype=float) - float(t[0])
    y = np.asarray(y, dtype=float)
    y0 = float(y[0])
    n_final = max(1, int(len(y) * FINAL_FRACTION))
    y_f = float(np.mean(y[-n_final:]))
    step = target - y0
    sse = target - y_f
    itae = float(np.trapezoid(t * np.abs(target - y), t))
    if abs(step) < 1e-9:
        return StepResponse(step, y_f, None, None, None, sse, itae, False)
    direction = 1.0 if step > 0 else -1.0
    # Everything in units of the commanded step, positive in the direction of motion.
    yn = (y - y0) / abs(step) * direction
    fn = (y_f - y0) / abs(step) * direction
    overshoot = max(0.0, float(yn.max()) - fn) * 100.0
    rise = None
    if fn >= 0.1:
        above10 = np.flatnonzero(yn >= 0.1 * fn)
        above90 = np.flatnonzero(yn >= 0.9 * fn)
        rise = float(t[above90[0]] - t[above10[0]])
    outside = np.flatnonzero(np.abs(yn - fn) > SETTLING_BAND)
    if outside.size == 0:
        settling: float | None = 0.0
    elif outside[-1] + 1 < len(t):
        settling = float(t[outside[-1] + 1])
    else:
        settling = None
    tail = int(len(y) * (1 - STILL_MOVING_FRACTION))
    settled = bool(np.all(np.abs(yn[tail:] - fn) <= SETTLING_BAND))
    swing = float(np.ptp(yn[tail:]))
    return StepResponse(step, y_f, overshoot, rise, settling, sse, itae, settled, swing)
