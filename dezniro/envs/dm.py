"""dm_env environments over the same episode the run loop steps, through dm_control's ``rl.control``.

``control.Environment`` owns a ``Physics`` made from our compiled model (``Physics.from_model``), and our
``EpisodeTask`` adapts the scenario's episode to dm_control's ``control.Task``:

- ``initialize_episode``: the scenario's episode over the Physics' data (``Episode.on``), ``reset(seed)``
  (the scenario's initial state);
- ``before_step``: the episode's ``apply(action)``: due world changes, ``ctrl = action``, the observers;
- the Physics steps as the episode integrates (``Episode.integrate``: ``mj_step2``, the observers'
  ``solved``, ``mj_step`` for the remaining substeps, ``mj_step1``, the tick counted and the state checked),
  the very sequence of ``Episode.step`` (the environment writes no state itself),
  so a scripted controller driven through the environment gives the trajectory of ``run-scenario`` to the
  bit (a test checks it);
- action spec: every actuator, in id order, within its control range, named ``<group>/<actuator>``, of the
  scenario as an agent drives it (``SimulatedTask.for_agent``: a torque scenario's arm on the seven motors of
  its Python law, deciding every physics step, where MuJoCo's own law would take switches and feed-forward);
- observations: each actuator group's joint positions and velocities, and the position of every site the
  task logs (``site/<name>``);
- reward: sparse, at the last step: 1.0 if every success criterion of the scenario holds on the metrics
  measured from the episode's log (the same measurement as ``run-scenario``), else 0.0; the metrics are
  then in ``EpisodeTask.metrics``. A sweep's environment steps the run its video shows (one episode), whose
  arm metrics its sweep criteria do not name: its reward is 0.
- time limit: the scenario's ``duration_s`` (the episode ends after its last tick).
"""

from __future__ import annotations

import collections
from collections.abc import Sequence
from typing import Any

import dm_env
import mujoco
import numpy as np
from dm_control.mujoco import Physics
from dm_control.mujoco.wrapper import MjModel as WrappedModel
from dm_control.rl import control
from dm_env import specs

from dezniro.errors import ScenarioError
from dezniro.metrics.record import Scalar
from dezniro.scenario import Scenario
from dezniro.sim.episode import Episode
from dezniro.tasks import load as load_scenario
from dezniro.tasks import task_of
from dezniro.tasks.base import Built, Ended, SimulatedTask, SweepTask, build_run, run_baselines


class EpisodePhysics(Physics):  # type: ignore[misc]  # dm_control ships no types: its Physics is Any to mypy
    """dm_control's Physics stepped as its episode integrates (``mj_step2``, the observers' ``solved``,
    ``mj_step`` for the rest, ``mj_step1``), without the per-step warning context: the episode checks the
    state every 50 ticks and at the end, as the run loop does, and raises SimulationDiverged (the check costs
    ~25 µs a step in Python otherwise)."""

    def after_reset(self) -> None:
        """dm_control's forward after a reset (actuation disabled), then ``mj_step1`` again: the derived
        quantities the first ``mj_step2`` uses are then those ``Episode.reset`` leaves, as in the run loop. (The
        discrete integrator's step uses the velocity stage's actuator damping, which that forward leaves out:
        without this the environment's first step differed from run-scenario's by 1e-5 m/s.)"""
        super().after_reset()
        mujoco.mj_step1(self.model.ptr, self.data.ptr)

    episode: Episode | None = None  # set by EpisodeTask: the episode whose data this Physics holds

    def step(self, nstep: int = 1) -> None:
        assert self.episode is not None, "an EpisodePhysics steps the episode of its EpisodeTask"
        self.episode.integrate(nstep)


class EpisodeTask(control.Task):  # type: ignore[misc]  # dm_control ships no types: control.Task is Any
    """A scenario's episode as a dm_control task (see the module docstring)."""

    def __init__(self, scenario: Scenario[Any], task: SimulatedTask[Any, Any, Any], built: Built[Any],
                 seed: int = 0) -> None:
        self.scenario = scenario
        self.task = task
        self.built = built
        self.seed = seed
        self.metrics: dict[str, Scalar] | None = None
        self.contradiction: str | None = None  # what the run contradicts of the file's declarations
        self.episode = built.episode  # replaced at each reset by the episode over the Physics' data
        model = built.episode.model
        self._groups = built.episode.groups
        self._act_ids = {g: [model.actuator(a).id for a in acts] for g, acts in self._groups.items()}
        self._qadr = {g: np.array([model.jnt_qposadr[model.actuator_trnid[a][0]] for a in ids], dtype=np.intp)
                      for g, ids in self._act_ids.items()}
        self._dadr = {g: np.array([model.jnt_dofadr[model.actuator_trnid[a][0]] for a in ids], dtype=np.intp)
                      for g, ids in self._act_ids.items()}
        self._sites = [(name, model.site(name).id) for name in built.logger.site_names]
        # The observations' names and shapes follow from the model: the specs exist before the first reset
        shapes = [(f"{g}/qpos", (len(ids),)) for g, ids in self._act_ids.items()]
        shapes += [(f"{g}/qvel", (len(ids),)) for g, ids in self._act_ids.items()]
        shapes += [(f"site/{name}", (3,)) for name, _ in self._sites]
        self._observation_spec = collections.OrderedDict(
            (key, specs.Array(shape, np.float64, name=key)) for key, shape in shapes)
        names = [""] * model.nu
        for g, ids in self._act_ids.items():
            for a in ids:
                names[a] = f"{g}/{model.actuator(a).name}"
        lo, hi = model.actuator_ctrlrange.T.copy()
        unlimited = ~model.actuator_ctrllimited.astype(bool)
        lo[unlimited], hi[unlimited] = -np.inf, np.inf
        self._action_spec = specs.BoundedArray((model.nu,), np.float64, lo, hi, name="\t".join(names))

    def initialize_episode(self, physics: Physics) -> None:
        self.metrics, self.contradiction = None, None
        episode = self.built.episode.on(physics.data.ptr)
        episode.reset(self.seed)
        physics.episode = self.episode = episode
        data = episode.data
        qpos, qvel, xpos = data.qpos, data.qvel, data.site_xpos
        self._obs_plan: list[tuple[str, np.ndarray, Any]] = [(f"{g}/qpos", qpos, self._qadr[g]) for g in self._groups]
        self._obs_plan += [(f"{g}/qvel", qvel, self._dadr[g]) for g in self._groups]
        self._obs_plan += [(f"site/{name}", xpos, np.intp(sid)) for name, sid in self._sites]

    def before_step(self, action: Any, physics: Physics) -> None:
        self.episode.apply(action)

    def after_step(self, physics: Physics) -> None:
        if self.episode.done:
            self.episode.finish()
            log = self.built.logger.arrays()
            baselines = run_baselines(self.task, self.built)
            measured = self.task.measure(self.scenario.params, self.built.state, log, baselines)
            self.metrics, self.contradiction = measured.metrics.flat(), measured.contradiction

    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        return self._action_spec

    def get_observation(self, physics: Physics) -> collections.OrderedDict[str, np.ndarray]:
        return collections.OrderedDict([(key, source.take(index, axis=0)) for key, source, index in self._obs_plan])

    def get_reward(self, physics: Physics) -> float:
        if self.metrics is None:
            return 0.0
        failures = [c.failure(self.metrics.get(c.metric)) for c in self.scenario.common.success]
        return 1.0 if not any(failures) and self.contradiction is None else 0.0

    def get_termination(self, physics: Physics) -> float | None:
        return 1.0 if self.episode.done else None

    def observation_spec(self, physics: Physics) -> collections.OrderedDict[str, specs.Array]:
        return self._observation_spec


def episode_scenario(scenario: Scenario[Any]) -> tuple[SimulatedTask[Any, Any, Any], Scenario[Any]] | None:
    """The simulating task and scenario an environment steps: the scenario's own, or a sweep's video row (a
    sweep is many episodes; its environment steps the one its video shows); None for a task without physics."""
    task = task_of(scenario)
    if isinstance(task, SweepTask):
        row = task.video_row(scenario)
        return (task.row_task, row) if row is not None else None
    return (task, scenario) if isinstance(task, SimulatedTask) else None


def make(scenario: Scenario[Any], seed: int | None = None) -> control.Environment:
    """The environment of a loaded scenario (its seed unless another is given)."""
    found = episode_scenario(scenario)
    if found is None:
        raise ScenarioError(f"{scenario.source}: task '{scenario.common.task}' does not simulate: no environment")
    task, scenario = found
    scenario = task.for_agent(scenario)  # an agent's actions reach actuators a policy can drive
    built = build_run(task, scenario)
    if isinstance(built, Ended):
        raise ScenarioError(f"{scenario.source}: nothing to step: {built.measured.hint}")
    physics = EpisodePhysics.from_model(WrappedModel(built.episode.model))
    episode_task = EpisodeTask(scenario, task, built, scenario.seed if seed is None else seed)
    return control.Environment(physics, episode_task, n_sub_steps=built.episode.substeps, legacy_step=True)


def load(name_or_path: str, overrides: Sequence[str] = (), seed: int | None = None) -> control.Environment:
    """Read a scenario file (a shipped name or a path, with ``--set`` style overrides) as an environment."""
    return make(load_scenario(name_or_path, overrides), seed)


def play_scripted(env: control.Environment) -> tuple[dm_env.TimeStep, int]:
    """Run one episode with the scenario's own controller choosing every action (as ``run-scenario`` does);
    returns the last TimeStep and the number of steps."""
    task: EpisodeTask = env.task
    ts = env.reset()
    controller, data = task.built.controller(), task.episode.data
    controller.reset(task.episode.model, data)
    steps = 0
    while not ts.last():
        ts = env.step(controller(data))
        steps += 1
    return ts, steps
