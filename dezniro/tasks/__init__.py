"""The task registry: ``task = "<name>"`` in a scenario file picks one of these."""

from __future__ import annotations

from dezniro.tasks.arm import ArmTargetsTask
from dezniro.tasks.base import Task
from dezniro.tasks.gain_sweep import GainSweepTask
from dezniro.tasks.manipulate import ManipulateTask
from dezniro.tasks.plan import DriveTask, PlanTask

TASKS: dict[str, Task] = {task.name: task for task in (ArmTargetsTask(), GainSweepTask(), PlanTask(), DriveTask(), ManipulateTask())}
