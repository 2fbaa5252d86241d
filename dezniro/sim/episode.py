"""One episode of a compiled model: ``reset(seed)``, ``step(command)`` for one control tick, ``done``.

The episode owns time. Per control tick, in this order::

    (mj_step1 has run)  positions, velocities and everything derived from them (site poses, qfrc_bias, qM)
                        are consistent with the current state: whoever decides the command may read any of it
    step(command)       scheduled world changes that are due apply (an obstacle appears), ctrl = command,
                        observers see the state at t and the command applied from t,
                        mj_step2 (the tick's first physics step: actuation, the constraint solve, integration),
                        the observers' ``solved`` (the contacts and constraint forces of the state at t),
                        mj_step for the remaining substeps, mj_step1 for the next tick

``run_ticks(controller, k)`` runs k such ticks, each commanded by the controller; ``step(command)`` is one of
them. ``apply`` and ``advance`` are a tick's two halves, for dm_control's Physics, which integrates itself.

This is MuJoCo's own ``mj_step`` split in two (valid for the Euler and implicit integrators, not RK4), the
same sequence as dm_control's ``Physics.step`` with ``legacy_step``: so a dm_env environment stepping this
episode integrates the very same trajectory. The physics timestep comes from the model; the control period
must be an integer multiple of it (it may equal it, as torque control needs).

Nothing outside writes ``data``: ``data`` is exposed for reading (controllers, policies, viewers).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from dezniro.errors import ScenarioError, SimulationDiverged

# How often the episode checks for a diverged simulation [control ticks]; a check costs ~1 µs.
HEALTH_CHECK_TICKS = 50

_WARNINGS_THAT_STOP = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)


class Observer(Protocol):
    """Watches the run: a video recorder, a trajectory logger, a metric probe."""

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, n_ticks: int) -> None:
        """Called once before the first tick with the number of observations to come (ticks + final state)."""

    def __call__(self, data: mujoco.MjData) -> None:
        """Called after every control tick's command is applied, before physics integrates it."""


class SolveObserver(Observer, Protocol):
    """An observer that also reads what the tick's constraint solve found: called right after the tick's first
    ``mj_step2``, when ``data.contact``, ``efc_force`` and ``qfrc_actuator`` are those of the state its
    ``__call__`` saw (the integration has moved only positions and velocities on)."""

    needs_solve: bool  # read at each reset: False skips ``solved`` (nothing to read this episode)

    def solved(self, data: mujoco.MjData) -> None:
        """The contacts and forces of the tick just observed."""


def solve_observers(observers: Sequence[Observer]) -> tuple[Callable[[mujoco.MjData], None], ...]:
    """The ``solved`` methods of those observers that have one and need it."""
    out = []
    for obs in observers:
        solved = getattr(obs, "solved", None)
        if callable(solved) and getattr(obs, "needs_solve", True):
            out.append(solved)
    return tuple(out)


InitialState = Callable[[mujoco.MjModel, mujoco.MjData, int], None]


@dataclass(frozen=True)
class WorldChange:
    """A change to the world at a time, made by the episode (never by a controller): e.g. the lab's red
    sphere appearing beside the elbow at t = 2 s, as a mocap body moved from its parking place."""

    time_s: float
    apply: Callable[[mujoco.MjData], None]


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


class Episode:
    """A compiled model stepped one control tick at a time.

    Args:
        model: the compiled model.
        data: its data (``Physics.data.ptr`` when a dm_control Physics owns it).
        duration_s: simulated time of the whole episode [s].
        control_dt_s: control period [s], an integer multiple of the model's timestep.
        initial_state: sets ``data``'s state at reset, given the seed (``data`` has just been reset to qpos0).
        observers: called after every command, and once more on the final state.
        changes: world changes at given times.
        groups: actuator groups by name (e.g. ``left_arm``), each an ordered tuple of actuator names.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        duration_s: float,
        control_dt_s: float,
        initial_state: InitialState | None = None,
        observers: Sequence[Observer] = (),
        changes: Sequence[WorldChange] = (),
        groups: Mapping[str, tuple[str, ...]] | None = None,
    ) -> None:
        if model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4:
            raise ScenarioError("the step loop splits mj_step into mj_step1/mj_step2, which RK4 does not allow")
        self.model = model
        self.data = data
        self.control_dt_s = control_dt_s
        self.substeps = substeps(model, control_dt_s)
        self.n_ticks = round(duration_s / control_dt_s)
        self.observers = list(observers)
        self.changes = sorted(changes, key=lambda c: c.time_s)
        self.groups = dict(groups) if groups is not None else {"all": tuple(_actuator_names(model))}
        self._initial_state = initial_state
        self._tick = 0
        self._pending: list[WorldChange] = []
        self.seed = 0
        self._bind()

    @property
    def done(self) -> bool:
        """True once every tick of the episode has run."""
        return self.tick >= self.n_ticks

    def reset(self, seed: int = 0) -> None:
        """Put the model in its initial state for ``seed``; observers start afresh."""
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        if self._initial_state is not None:
            self._initial_state(model, data, seed)
        self.seed = seed
        self._tick = 0
        self._pending = list(self.changes)
        self._next_change_s = self._pending[0].time_s if self._pending else math.inf
        mujoco.mj_step1(model, data)
        for obs in self.observers:
            obs.reset(model, data, self.n_ticks + 1)
        self._bind()

    def apply(self, command: Sequence[float] | np.ndarray) -> None:
        """The first half of a tick: due world changes, the command into ``ctrl``, the observers."""
        data = self.data
        if self._pending and data.time + 1e-9 >= self._next_change_s:
            self._apply_changes()
        self._ctrl[:] = command
        for obs in self._observers:
            obs(data)

    def advance(self) -> None:
        """The second half of a tick: integrate one control period, then bring derived quantities up to date."""
        self.integrate(self.substeps)
        self.tick += 1
        if not self.tick % HEALTH_CHECK_TICKS:
            check_health(self.data)

    def integrate(self, nstep: int) -> None:
        """``nstep`` physics steps from an applied command: ``mj_step2``, the observers' ``solved``, ``mj_step``
        for the rest, ``mj_step1`` (a dm_control Physics' step is this)."""
        model, data = self.model, self.data
        mujoco.mj_step2(model, data)
        for solved in self._solved:
            solved(data)
        if nstep > 1:
            mujoco.mj_step(model, data, nstep - 1)
        mujoco.mj_step1(model, data)

    def step(self, command: Sequence[float] | np.ndarray) -> None:
        """One control tick with ``command`` (for whoever steps the episode from outside: a policy, a viewer)."""
        self.run_ticks(lambda data: command, 1)

    def run_ticks(self, decide: Callable[[mujoco.MjData], Sequence[float] | np.ndarray], ticks: int) -> None:
        """``ticks`` control ticks, each commanded by ``decide(data)`` (a controller). The constructor and
        ``reset`` replace this method with the same work bound to the episode's model and data (``_bind``): it
        is the hot path, where attribute lookups and one Python call per tick cost as much as the arm's PID."""

    def _bind(self) -> None:
        model, data, ctrl = self.model, self.data, self.data.ctrl
        observers = tuple(self.observers)
        solved_all = solve_observers(observers)
        self._ctrl, self._observers, self._solved = ctrl, observers, solved_all
        step1, step2, mj_step = mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_step
        rest = self.substeps - 1
        episode = self
        tick = self._tick
        has_changes = bool(self._pending)

        def run_ticks(decide: Callable[[mujoco.MjData], Sequence[float] | np.ndarray], ticks: int) -> None:
            nonlocal tick
            for _ in range(ticks):
                if has_changes and episode._pending and data.time + 1e-9 >= episode._next_change_s:
                    episode._apply_changes()
                ctrl[:] = decide(data)
                for obs in observers:
                    obs(data)
                step2(model, data)
                for solved in solved_all:
                    solved(data)
                if rest:
                    mj_step(model, data, rest)
                step1(model, data)
            before, tick = tick, tick + ticks
            if before // HEALTH_CHECK_TICKS != tick // HEALTH_CHECK_TICKS:
                check_health(data)

        def ticks_run() -> int:
            return tick

        def set_ticks(value: int) -> None:
            nonlocal tick
            tick = value

        self.run_ticks = run_ticks  # type: ignore[method-assign]
        self._ticks, self._set_ticks = ticks_run, set_ticks

    @property
    def tick(self) -> int:
        """Control ticks run since the reset."""
        return self._ticks()

    @tick.setter
    def tick(self, value: int) -> None:
        self._set_ticks(value)

    def finish(self) -> None:
        """After the last tick: check the state and show it to the observers, the last command still applied."""
        check_health(self.data)
        for obs in self.observers:
            obs(self.data)

    def _apply_changes(self) -> None:
        while self._pending and self.data.time + 1e-9 >= self._pending[0].time_s:
            self._pending.pop(0).apply(self.data)
        self._next_change_s = self._pending[0].time_s if self._pending else math.inf


def _actuator_names(model: mujoco.MjModel) -> list[str]:
    return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) or f"actuator{i}" for i in range(model.nu)]


def check_health(data: mujoco.MjData) -> None:
    """Raise SimulationDiverged on a MuJoCo warning of a bad state or a non-finite state."""
    for w in _WARNINGS_THAT_STOP:
        if data.warning[w].number > 0:
            raise SimulationDiverged(
                f"MuJoCo warning {mujoco.mjtWarning(w).name} at t = {data.time:.3f} s "
                f"(index {data.warning[w].lastinfo}): the simulation diverged"
            )
    if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
        raise SimulationDiverged(f"non-finite state at t = {data.time:.3f} s: the simulation diverged")
