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
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, get_args

import mujoco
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
# A joint that ends short of its target by more than this fraction of the step does not reach it.
INSUFFICIENT_FRACTION = 0.25
# A PD loop holding a step reference never gains energy: V = kinetic + gravity + ½ Σ Kp e² has dV/dt =
# −q̇ᵀ Kd q̇ ≤ 0 (an undamped P loop keeps V constant and oscillates for ever; MuJoCo's symplectic step keeps
# it within a few %: 3.6 % measured for the lab's undamped 100/0/0). A PD row whose V rises more than this
# fraction of the step's energy above its lowest so far has been pumped by its controller: unstable. (An
# integral term adds energy by design, so the test is for PD rows; an unstable loop grows far beyond this.)
ENERGY_GROWTH = 0.10

# The classes a gain row is judged in, from the lab's words (its tables' verdicts) and from MuJoCo's measures.
RowClass = Literal["unstable", "oscillatory", "underdamped", "insufficient torque", "droops", "slow", "good"]
ROW_CLASSES: tuple[RowClass, ...] = get_args(RowClass)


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


def loop_energy(
    model: mujoco.MjModel, qpos: NDArray[np.float64], qvel: NDArray[np.float64], kp: Sequence[float],
    q_goal: NDArray[np.float64], torque_limit: Sequence[float],
) -> NDArray[np.float64]:
    """V(t) [J] of a joint PD loop holding ``q_goal``: MuJoCo's kinetic energy (armature included) and
    gravitational potential energy at every logged state, plus the controller's spring energy: ∫ sat(Kp e) de
    per joint, ½ Kp e² while Kp e is within the motor's ``torque_limit`` and linear in e beyond it (the
    saturated spring is what the joint feels)."""
    flags = model.opt.enableflags
    model.opt.enableflags = flags | mujoco.mjtEnableBit.mjENBL_ENERGY
    data = mujoco.MjData(model)
    kinetic_and_gravity = np.empty(len(qpos))
    try:
        for i, (q, v) in enumerate(zip(qpos, qvel)):
            data.qpos[:] = q
            data.qvel[:] = v
            mujoco.mj_forward(model, data)
            kinetic_and_gravity[i] = data.energy[0] + data.energy[1]
    finally:
        model.opt.enableflags = flags
    k = np.asarray(kp, dtype=float)
    lim = np.asarray(torque_limit, dtype=float)
    e = np.abs(np.asarray(q_goal, dtype=float) - np.asarray(qpos, dtype=float))
    e_sat = np.divide(lim, k, out=np.full_like(k, np.inf), where=k > 0)  # the error where the spring saturates
    beyond = np.maximum(e - e_sat, 0.0)  # how far past saturation (0 for an unlimited motor)
    within = np.minimum(e, e_sat)
    spring = 0.5 * k * within**2 + np.where(beyond > 0, lim, 0.0) * beyond
    return kinetic_and_gravity + spring.sum(axis=1)


def energy_growth(v: NDArray[np.float64], v_goal: float) -> float:
    """The largest rise of V above its lowest value so far, as a fraction of the step's energy V(0) − V_goal
    (``v_goal``: V at rest on the goal); inf for a non-finite V."""
    if not np.all(np.isfinite(v)):
        return math.inf
    scale = max(abs(float(v[0]) - v_goal), 1e-12)
    return float(np.max(v - np.minimum.accumulate(v))) / scale


def row_classes(
    responses: Sequence[StepResponse], slow_s: float, diverged: bool = False, energy_grows: bool = False
) -> tuple[RowClass, ...]:
    """What MuJoCo shows for one gain row, as every class any of its joints shows (in ``RowClass`` order, worst
    first); ``good`` only where no joint shows anything else. A row whose simulation diverged, or whose loop
    energy grew (``energy_growth`` above ``ENERGY_GROWTH``), is ``unstable``.

    - unstable: diverged, or the loop's energy grew
    - oscillatory: overshoot above 25 %, or a sustained oscillation (not settled, swinging beyond the band)
    - underdamped: overshoot 5–25 %
    - insufficient torque: ends short of the target by more than a quarter of the step
    - droops: a steady-state error of 2 % of the step or more (gravity against Kp, without an integral)
    - slow: settles later than ``slow_s`` (or is still creeping towards the target at the end)
    """
    if diverged:
        return ("unstable",)
    found: set[str] = {"unstable"} if energy_grows else set()
    for r in responses:
        if not math.isfinite(r.final_rad):
            found.add("unstable")
            continue
        if r.overshoot_pct is None:  # a joint that was not stepped: nothing to judge
            continue
        oscillating = not r.settled and r.tail_swing > 2 * SETTLING_BAND
        if r.overshoot_pct > UNDERDAMPED_MAX_PCT or oscillating:
            found.add("oscillatory")
        elif r.overshoot_pct > WELL_DAMPED_MAX_PCT:
            found.add("underdamped")
        error = abs(r.steady_state_error_rad) / abs(r.step_rad)
        if error > INSUFFICIENT_FRACTION:
            found.add("insufficient torque")
        elif error > SSE_FRACTION:
            found.add("droops")
        if not oscillating and (not r.settled or (r.settling_time_s or 0.0) > slow_s):
            found.add("slow")
    if not found:
        return ("good",)
    return tuple(c for c in ROW_CLASSES if c in found)
