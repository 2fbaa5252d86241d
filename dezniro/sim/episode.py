"""One episode of a compiled model: ``reset(seed)``, ``step(command)`` for one control tick, ``done``.

The episode owns time. Per control tick, in this order::

    (mj_step1 has run)  positions, velocities and everything derived from them (site poses, qfrc_bias, qM)
                        are consistent with the current state: whoever decides the command may read any of it
    step(command)       scheduled world changes that are due apply (an obstacle appears), ctrl = command,
                        observers see the state at t and the command applied from t,
                        mj_step2 (the tick's first physics step: actuation, the constraint solve, integration),
                        the observers' ``solved`` (the contacts and constraint forces of the state at t),
                        mj_step for the remaining substeps, mj_step1 for the next tick

``step(command)`` is one tick; ``run_ticks(controller, k)`` runs k of them, each commanded by the controller.
``apply`` and ``integrate`` are a tick's two halves, for dm_control's Physics, which integrates itself: there
is no other implementation of a tick (the run loop, the dm_env environment and the benchmark all call these).

This is MuJoCo's own ``mj_step`` split in two (valid for the Euler and implicit integrators, not RK4), the
same sequence as dm_control's ``Physics.step`` with ``legacy_step``: so a dm_env environment stepping this
episode integrates the very same trajectory. The physics timestep comes from the model; the control period
must be an integer multiple of it (it may equal it, as torque control needs).

Nothing outside writes ``data``: ``data`` is exposed for reading (controllers, policies, viewers). Whoever owns
other data for the same model (a dm_control Physics) gets the same episode over it with ``on(data)``.
"""

from __future__ import annotations

import math
from collections import deque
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
        command_delay_ticks: the commands reach the actuators this many control ticks late (a transport
            delay, the lab's figure of position and velocity control under delay); the channel starts full of
            the first command, as if it had been sent since before the start.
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
        command_delay_ticks: int = 0,
    ) -> None:
        if model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4:
            raise ScenarioError("the step loop splits mj_step into mj_step1/mj_step2, which RK4 does not allow")
        self.model = model
        self.data = data
        self.duration_s = duration_s
        self.control_dt_s = control_dt_s
        self.substeps = substeps(model, control_dt_s)
        self.n_ticks = round(duration_s / control_dt_s)
        self.observers = list(observers)
        self.changes = sorted(changes, key=lambda c: c.time_s)
        self.groups = dict(groups) if groups is not None else {"all": tuple(_actuator_names(model))}
        self._initial_state = initial_state
        self.command_delay_ticks = command_delay_ticks
        self._in_flight: deque[np.ndarray] = deque()
        self.tick = 0  # control ticks run since the reset
        self._pending: list[WorldChange] = []
        self._next_change_s = math.inf
        self.seed = 0
        self._ctrl = data.ctrl
        self._observers: tuple[Observer, ...] = ()
        self._solved: tuple[Callable[[mujoco.MjData], None], ...] = ()

    def on(self, data: mujoco.MjData) -> Episode:
        """The same episode (model, duration, initial state, observers, world changes, groups) over ``data``:
        for an owner of its own data, such as a dm_control Physics."""
        return Episode(self.model, data, self.duration_s, self.control_dt_s, self._initial_state, self.observers,
                       self.changes, self.groups, self.command_delay_ticks)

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
        self.tick = 0
        self._in_flight.clear()
        self._pending = list(self.changes)
        self._next_change_s = self._pending[0].time_s if self._pending else math.inf
        mujoco.mj_step1(model, data)
        # The observers are fixed from the reset to the end of the episode (a viewer joins before it).
        self._observers = tuple(self.observers)
        self._solved = solve_observers(self._observers)
        for obs in self._observers:
            obs.reset(model, data, self.n_ticks + 1)

    def apply(self, command: Sequence[float] | np.ndarray) -> None:
        """The first half of a tick: due world changes, the command into ``ctrl``, the observers."""
        data = self.data
        if self._pending and data.time + 1e-9 >= self._next_change_s:
            self._apply_changes()
        if self.command_delay_ticks:
            sent = np.array(command, dtype=np.float64)
            if not self._in_flight:  # the first tick: the channel already holds this command, sent before
                self._in_flight.extend(sent.copy() for _ in range(self.command_delay_ticks))
            self._in_flight.append(sent)
            command = self._in_flight.popleft()
        self._ctrl[:] = command
        for obs in self._observers:
            obs(data)

    def integrate(self, nstep: int | None = None) -> None:
        """The second half of a tick: ``nstep`` physics steps from the applied command (the control period's
        substeps unless told): ``mj_step2``, the observers' ``solved``, ``mj_step`` for the rest, ``mj_step1``
        for the next tick; the tick is counted and, every ``HEALTH_CHECK_TICKS``, the state checked. (A
        dm_control Physics' step is this call, with its ``n_sub_steps``.)"""
        model, data = self.model, self.data
        mujoco.mj_step2(model, data)
        for solved in self._solved:
            solved(data)
        rest = (self.substeps if nstep is None else nstep) - 1
        if rest > 0:
            mujoco.mj_step(model, data, rest)
        mujoco.mj_step1(model, data)
        self.tick += 1
        if not self.tick % HEALTH_CHECK_TICKS:
            check_health(data)

    def step(self, command: Sequence[float] | np.ndarray) -> None:
        """One control tick with ``command`` (for whoever steps the episode from outside: a policy, a viewer)."""
        self.apply(command)
        self.integrate()

    def run_ticks(self, decide: Callable[[mujoco.MjData], Sequence[float] | np.ndarray], ticks: int) -> None:
        """``ticks`` control ticks, each commanded by ``decide(data)`` (a controller): ``step`` of its command."""
        data = self.data
        for _ in range(ticks):
            self.apply(decide(data))
            self.integrate()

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
