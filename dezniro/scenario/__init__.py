"""Scenario files as data: the schema every file shares, validation, loading. A leaf: it imports no task."""

from dezniro.scenario.files import TaskKind, beside, describe, find, load, scenario_files
from dezniro.scenario.schema import CiConfig, Common, Criterion, Expect, Scenario
from dezniro.scenario.validate import from_dict

__all__ = ["CiConfig", "Common", "Criterion", "Expect", "Scenario", "TaskKind", "beside", "describe", "find",
           "from_dict",
           "load", "scenario_files"]
