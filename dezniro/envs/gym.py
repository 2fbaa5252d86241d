"""Every simulating scenario as a Gymnasium environment, over the dm_env environment of ``dezniro.envs``::

    >>> import gymnasium
    >>> import dezniro.envs  # registers dezniro/<scenario>-v0 for every shipped scenario that simulates one run
    >>> env = gymnasium.make("dezniro/brick-pass-v0")                  # or normalize_actions=True: [-1, 1]
    >>> env = gymnasium.make("dezniro/Scenario-v0", scenario="path/to/mine.toml", overrides=["seed=3"])

The adapter is small and our own (Farama's shimmy bridges dm_control suites, but pins Gymnasium and reads a
dm_control ``Environment``'s internals): observations are a ``Dict`` of the dm_env observations (each joint
group's ``qpos``/``qvel``, each logged site's position), unbounded ``Box`` es of float64; the action is every
actuator in id order, a ``Box`` over their control ranges, or over [-1, 1] with ``normalize_actions=True``
(mapped linearly onto the ranges; every actuator must then have one). ``reset(seed=s)`` starts the scenario's
initial state for seed ``s`` (the file's seed otherwise). The episode lasts the scenario's ``duration_s``:
its end is a time limit (``truncated``), with the sparse reward of the dm_env environment at the last step
(1.0 if the file's success criteria hold, measured as ``run-scenario`` measures them; the metrics are then in
``info["metrics"]``). A sweep's environment (its video row) is ``dezniro.envs.load``'s.
"""

from __future__ import annotations

import tomllib
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from dezniro.envs.dm import load
from dezniro.errors import ScenarioError
from dezniro.scenario import scenario_files
from dezniro.tasks import TASKS
from dezniro.tasks.base import SimulatedTask

NAMESPACE = "dezniro"


class DezniroEnv(gymnasium.Env[dict[str, Any], NDArray[np.float64]]):
    """A scenario's episode as a Gymnasium environment (see the module docstring)."""

    metadata = {"render_modes": []}  # noqa: RUF012 - Gymnasium declares it a plain attribute

    def __init__(self, scenario: str, overrides: Sequence[str] = (), normalize_actions: bool = False) -> None:
        self.dm = load(scenario, overrides)
        spec = self.dm.action_spec()
        self._lo, self._hi = np.asarray(spec.minimum, dtype=np.float64), np.asarray(spec.maximum, dtype=np.float64)
        self.normalize_actions = normalize_actions
        if normalize_actions:
            if not (np.isfinite(self._lo).all() and np.isfinite(self._hi).all()):
                raise ScenarioError(f"{scenario}: normalize_actions needs every actuator to have a control range")
            self.action_space = spaces.Box(-1.0, 1.0, shape=spec.shape, dtype=np.float64)
        else:
            self.action_space = spaces.Box(self._lo, self._hi, shape=spec.shape, dtype=np.float64)
        self.observation_space = spaces.Dict({
            key: spaces.Box(-np.inf, np.inf, shape=s.shape, dtype=np.float64)
            for key, s in self.dm.observation_spec().items()})
        self._file_seed = self.dm.task.seed

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
        super().reset(seed=seed)
        self.dm.task.seed = self._file_seed if seed is None else int(seed)
        ts = self.dm.reset()
        return self._observation(ts.observation), {}

    def step(self, action: NDArray[np.float64]) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64)
        if self.normalize_actions:
            a = self._lo + (np.clip(a, -1.0, 1.0) + 1.0) * 0.5 * (self._hi - self._lo)
        ts = self.dm.step(a)
        info: dict[str, Any] = {}
        if ts.last():
            info["metrics"] = self.dm.task.metrics
        return self._observation(ts.observation), float(ts.reward or 0.0), False, bool(ts.last()), info

    def _observation(self, observation: Any) -> dict[str, NDArray[np.float64]]:
        return {key: np.asarray(value, dtype=np.float64) for key, value in observation.items()}


def env_id(scenario: str) -> str:
    """The Gymnasium id of a shipped scenario: ``dezniro/<name>-v0``."""
    return f"{NAMESPACE}/{scenario}-v0"


def register_all() -> list[str]:
    """Register ``dezniro/<name>-v0`` for every shipped scenario whose task simulates one run (read from the
    file's ``task`` key: nothing is built until ``make``), and ``dezniro/Scenario-v0`` for any file
    (``scenario=`` a name or a path); the ids registered."""
    ids = []
    for name, path in scenario_files().items():
        try:
            task = tomllib.loads(path.read_text(encoding="utf-8")).get("task")
        except (OSError, tomllib.TOMLDecodeError):
            continue  # an unreadable file is refused, with its reason, where it is loaded
        if isinstance(TASKS.get(str(task)), SimulatedTask):
            ids.append(env_id(name))
            if env_id(name) not in gymnasium.registry:
                gymnasium.register(id=env_id(name), entry_point="dezniro.envs.gym:DezniroEnv", kwargs={"scenario": name})
    generic = f"{NAMESPACE}/Scenario-v0"
    if generic not in gymnasium.registry:
        gymnasium.register(id=generic, entry_point="dezniro.envs.gym:DezniroEnv")
    return ids
