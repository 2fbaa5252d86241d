"""The one step loop every scenario runs through.

Each control tick, in this order::

    mj_step1         positions, velocities and everything derived from them (site poses, qfrc_bias, qM)
                     are now consistent with the current state, so controllers and observers may read any of it
    controller(d)    reads MjData, returns a command; it never steps physics
    d.ctrl = command
    observers(d)     see the state at time t and the command applied from t
    mj_step2         integrate to t + timestep; then mj_step for the remaining substeps of the control period

This is MuJoCo's own ``mj_step`` split in two (valid for the Euler and implicit integrators, not RK4), the
same trick as dm_control's ``Physics.step``: the controller sees up-to-date derived quantities for the cost
of one extra call per tick. The physics timestep comes from the model; the control period must be an
integer multiple of it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from dezniro.errors import ScenarioError, SimulationDiverged

# How often the loop checks for a diverged simulation [control ticks]; a check costs ~1 µs.
HEALTH_CHECK_TICKS = 50

_WARNINGS_THAT_STOP = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)


class Controller(Protocol):
    """Reads the simulation state and returns one command per actuator."""

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Resolve names and allocate buffers; called once before the first tick."""

    def __call__(self, data: mujoco.MjData) -> Sequence[float]:
        """The actuator command for this tick."""
        ...


class Observer(Protocol):
    """Watches the run: a video recorder, a trajectory logger, a metric probe."""

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, n_ticks: int) -> None:
        """Called once before the first tick with the number of ticks to come (plus the final state)."""

    def __call__(self, data: mujoco.MjData) -> None:
        """Called after every control tick's command is applied, before physics integrates it."""


@dataclass(frozen=True)
class LoopResult:
    """What the loop did: ticks run and simulated time [s]."""

    ticks: int
    sim_time_s: float


def substeps(model: mujoco.MjModel, control_dt_s: float) -> int:
    """Physics steps per control tick; refuses a control period that is not a multiple of the timestep."""
    ratio = control_dt_s / model.opt.timestep
    n = round(ratio)
    if n < 1 or not math.isclose(ratio, n, rel_tol=1e-9, abs_tol=1e-9):
        raise ScenarioError(
            f"control_dt_s = {control_dt_s:g} s is not a positive integer multiple of the model's "
            f"timestep {model.opt.timestep:g} s"
        )
    return n


def run(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    controller: Controller,
    observers: Sequence[Observer],
    duration_s: float,
    control_dt_s: float,
    progress: Callable[[float], None] | None = None,
) -> LoopResult:
    """Run ``duration_s`` of simulated time from the current state of ``data``.

    Raises:
        ScenarioError: the control period is not a multiple of the timestep, or the integrator is RK4.
        SimulationDiverged: MuJoCo reported a bad state or the state became non-finite.
    """
    if model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4:
        raise ScenarioError("the step loop splits mj_step into mj_step1/mj_step2, which RK4 does not allow")
    n_sub = substeps(model, control_dt_s)
    n_ticks = round(duration_s / control_dt_s)
    controller.reset(model, data)
    for obs in observers:
        obs.reset(model, data, n_ticks + 1)
    ctrl = data.ctrl
    step1, step2, step = mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_step
    rest = n_sub - 1
    # Ticks run in chunks so the health check costs nothing per tick; the inner loop is the hot path.
    for chunk in range(0, n_ticks, HEALTH_CHECK_TICKS):
        for _ in range(min(HEALTH_CHECK_TICKS, n_ticks - chunk)):
            step1(model, data)
            ctrl[:] = controller(data)
            for obs in observers:
                obs(data)
            step2(model, data)
            if rest:
                step(model, data, rest)
        _check_health(data)
        if progress is not None:
            progress(chunk / n_ticks)
    # The final state, observed with the last command still applied.
    step1(model, data)
    _check_health(data)
    for obs in observers:
        obs(data)
    if progress is not None:
        progress(1.0)
    return LoopResult(ticks=n_ticks, sim_time_s=n_ticks * control_dt_s)


def _check_health(data: mujoco.MjData) -> None:
    for w in _WARNINGS_THAT_STOP:
        if data.warning[w].number > 0:
            raise SimulationDiverged(
                f"MuJoCo warning {mujoco.mjtWarning(w).name} at t = {data.time:.3f} s "
                f"(index {data.warning[w].lastinfo}): the simulation diverged"
            )
    if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
        raise SimulationDiverged(f"non-finite state at t = {data.time:.3f} s: the simulation diverged")
