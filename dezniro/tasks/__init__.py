"""The task registry: ``task = "<name>"`` in a scenario file picks one of these; ``load`` reads a file for it."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from dezniro import scenario as _scenario
from dezniro.scenario import Scenario
from dezniro.tasks.arm import ArmTargetsTask
from dezniro.tasks.base import SimulatedTask, Task
from dezniro.tasks.drive import DriveTask
from dezniro.tasks.drive_compare import DriveCompareTask
from dezniro.tasks.gain_sweep import GainSweepTask
from dezniro.tasks.manipulate import ManipulateTask
from dezniro.tasks.plan import PlanTask
from dezniro.tasks.torque import TorqueTask
from dezniro.tasks.torque_sweep import TorqueSweepTask
from dezniro.tasks.velocity import VelocityTask

TASKS: dict[str, Task[Any]] = {
    task.name: task for task in (ArmTargetsTask(), GainSweepTask(), PlanTask(), DriveTask(), DriveCompareTask(),
                                 ManipulateTask(), VelocityTask(), TorqueTask(), TorqueSweepTask())
}


def load(name_or_path: str, overrides: Sequence[str] = ()) -> Scenario[Any]:
    """Read, override and validate a scenario file (a shipped name or a path) against its task.

    Raises:
        ScenarioError: one line naming the file, the key and what was expected.
    """
    return _scenario.load(name_or_path, overrides, TASKS)


def task_of(scenario: Scenario[Any]) -> Task[Any]:
    """The task a scenario names."""
    return TASKS[scenario.common.task]


def simulated(scenario: Scenario[Any]) -> SimulatedTask[Any] | None:
    """The scenario's task if it simulates (it can build a steppable episode), else None."""
    task = TASKS[scenario.common.task]
    return task if hasattr(task, "setup") else None  # type: ignore[return-value]


def is_sweep(scenario: Scenario[Any]) -> bool:
    """True for a task that runs many runs (rows of a sweep), each headless: a task says so with
    ``sweep = True``."""
    return bool(getattr(TASKS[scenario.common.task], "sweep", False))


__all__ = ["TASKS", "is_sweep", "load", "simulated", "task_of"]
