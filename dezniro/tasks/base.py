"""What a task is: the parameters it reads from a scenario file, and how it runs and measures itself."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Protocol

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.scenario import Scenario

Metrics = dict[str, float | int | bool | str | None]


@dataclass(frozen=True)
class RunContext:
    """Where and how a run writes: the output folder, whether to record video, progress and worker count."""

    out_dir: Path
    video: bool = True
    progress: Callable[[float], None] | None = None
    jobs: int = 1


@dataclass
class TaskResult:
    """What a run produced: task metrics (units in the key names), trajectory arrays and the model that ran."""

    metrics: Metrics
    arrays: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    spec: mujoco.MjSpec | None = None
    files: list[str] = field(default_factory=list)
    hint: str | None = None  # what went wrong and what to change, appended to the reason of a failed run
    summary: str | None = None  # one line the CLI prints: the result a person looks for first


class Task(Protocol):
    """A kind of scenario (``task = "..."`` in the file)."""

    name: ClassVar[str]
    Params: ClassVar[type[Any]]

    def validate(self, scenario: Scenario) -> None:
        """Check what the dataclasses cannot (targets reachable, names exist); raise a DezniroError."""

    def metric_names(self, scenario: Scenario) -> set[str]:
        """Every metric the task reports, so success criteria can be checked before running."""
        ...

    def run(self, scenario: Scenario, ctx: RunContext) -> TaskResult:
        """Run the scenario through the step loop and measure it."""
        ...


def build_model(scenario: Scenario) -> tuple[mujoco.MjSpec, mujoco.MjModel]:
    """Build and compile the scenario's model, and check its control period against the model's timestep.

    Errors name the scenario file and the key to change.
    """
    from dezniro.errors import ModelError, ScenarioError
    from dezniro.scenario import require_simulation_keys
    from dezniro.sim.loop import substeps
    from dezniro.sim.model import build_spec, compile_spec

    require_simulation_keys(scenario)
    assert scenario.common.model is not None
    try:
        spec = build_spec(scenario.common.model)
        model = compile_spec(spec)
    except ModelError as err:
        raise ModelError(f"{scenario.source}: {err}") from err
    try:
        substeps(model, scenario.common.control_dt_s)
    except ScenarioError as err:
        raise ScenarioError(f"{scenario.source}: key 'control_dt_s': {err}") from err
    return spec, model
