"""The task registry: ``task = "<name>"`` in a scenario file picks one of these; ``load`` reads a file for it."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

from dezniro import scenario as _scenario
from dezniro.scenario import Scenario
from dezniro.tasks.arm import ArmTargetsTask
from dezniro.tasks.base import ComputedTask, SimulatedTask, SimulationParams, SweepTask, Task
from dezniro.tasks.drive import DriveTask
from dezniro.tasks.drive_compare import DriveCompareTask
from dezniro.tasks.example import HoldTask
from dezniro.tasks.gain_sweep import GainSweepTask
from dezniro.tasks.manipulate import ManipulateTask
from dezniro.tasks.plan import PlanTask
from dezniro.tasks.torque import TorqueTask
from dezniro.tasks.torque_sweep import TorqueSweepTask
from dezniro.tasks.velocity import VelocityTask

TASKS: dict[str, Task[Any, Any]] = {
    task.name: task for task in (ArmTargetsTask(), GainSweepTask(), PlanTask(), DriveTask(), DriveCompareTask(),
                                 ManipulateTask(), VelocityTask(), TorqueTask(), TorqueSweepTask(), HoldTask())
}


def load(name_or_path: str, overrides: Sequence[str] = ()) -> Scenario[Any]:
    """Read, override and validate a scenario file (a shipped name or a path) against its task.

    Raises:
        ScenarioError: one line naming the file, the key and what was expected.
    """
    return _scenario.load(name_or_path, overrides, TASKS)


def task_of(scenario: Scenario[Any]) -> Task[Any, Any]:
    """The task a scenario names."""
    return TASKS[scenario.common.task]


def simulated(scenario: Scenario[Any]) -> SimulatedTask[Any, Any, Any] | None:
    """The scenario's task if it simulates one run (an episode to step, watch or wrap), else None."""
    task = TASKS[scenario.common.task]
    return task if isinstance(task, SimulatedTask) else None


def with_duration(scenario: Scenario[Any], duration_s: float) -> Scenario[Any]:
    """A copy with another ``duration_s`` (``[ci] duration_s``) where the task simulates; others as they are."""
    if isinstance(scenario.params, SimulationParams):
        return scenario.with_params(dataclasses.replace(scenario.params, duration_s=duration_s))
    return scenario


def is_sweep(scenario: Scenario[Any]) -> bool:
    """True for a task that runs many runs (rows of a sweep), each headless."""
    return isinstance(TASKS[scenario.common.task], SweepTask)


__all__ = ["TASKS", "ComputedTask", "SimulatedTask", "SweepTask", "Task", "is_sweep", "load", "simulated",
           "task_of", "with_duration"]
