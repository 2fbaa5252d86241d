"""What every scenario file has, and the typed scenario a task receives.

The top-level keys every task reads are here (``description``, ``task``, ``name``, ``seed``, ``[[success]]``,
``[expect]``, ``[ci]``, ``[controllers]``). Everything else in a file belongs to its task: the task's ``Params`` dataclass
declares it (for a simulating task ``duration_s``, ``control_dt_s``, ``[video]`` and its own sections), so
a key that the task does not read is an unknown key, not silently ignored.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, TypeVar

P = TypeVar("P")
NAME = re.compile(r"[^/\\\x00]{1,100}")  # a folder name: no path separator
# A controller of the user's for an actuator group: "path/to/file.py:ClassName" (dezniro.control.plugin).
CONTROLLER_SPEC = re.compile(r"(?P<file>.+\.py):(?P<cls>[A-Za-z_][A-Za-z0-9_]*)")


@dataclass(frozen=True)
class Criterion:
    """One success criterion: a metric and the bound it must meet, with the reason for the bound."""

    metric: str
    min: float | None = None
    max: float | None = None
    equals: bool | None = None
    why: str = ""

    def check(self) -> tuple[str, str] | None:
        """At least one bound is required."""
        if self.min is None and self.max is None and self.equals is None:
            return "metric", f"criterion on '{self.metric}' needs min, max or equals"
        return None

    def failure(self, value: Any) -> str | None:
        """None if ``value`` meets the criterion, else why it does not."""
        if value is None:
            return f"{self.metric} was not measured"
        if self.equals is not None:
            return None if bool(value) == self.equals else f"{self.metric} = {value}, expected {self.equals}"
        if self.min is not None and not value >= self.min:
            return f"{self.metric} = {value:.6g} < {self.min:g}"
        if self.max is not None and not value <= self.max:
            return f"{self.metric} = {value:.6g} > {self.max:g}"
        return None


@dataclass(frozen=True)
class Expect:
    """The outcome the lab expects. A scenario that shows a failure (the 30 kg payload with the old gains)
    says ``success = false``; CI checks the outcome matches, while ``run-scenario`` still exits 1."""

    success: bool = True


@dataclass(frozen=True)
class CiConfig:
    """How CI runs the scenario: a shorter duration where the criteria still mean something."""

    duration_s: float | None = field(default=None, metadata={"gt": 0.0, "max": 3600.0, "unit": "s"})


@dataclass(frozen=True)
class Common:
    """The keys every scenario file has, whatever its task."""

    description: str
    task: str
    name: str = ""
    seed: int = field(default=0, metadata={"min": 0, "max": 2**63 - 1})
    success: tuple[Criterion, ...] = ()
    expect: Expect = Expect()
    ci: CiConfig = CiConfig()
    # An actuator group's controller in place of the task's own: "hold" (stay where it starts) or a class of
    # the user's, "path/to/file.py:ClassName" (relative to the scenario file; see dezniro.control.plugin).
    controllers: dict[str, str] = field(default_factory=dict)

    def check(self) -> tuple[str, str] | None:
        """A name is a plain folder name (runs go to ``runs/<name>-<time>``): no path separator, not hidden;
        a controller is ``hold`` or ``file.py:ClassName``."""
        if self.name and (not NAME.fullmatch(self.name) or self.name.startswith(".")):
            return "name", (f"expected a folder name of 1 to 100 characters, without '/' or '\\' and not "
                            f"starting with '.', got {self.name!r}")
        for group, text in self.controllers.items():
            if text != "hold" and not CONTROLLER_SPEC.fullmatch(text):
                return f"controllers.{group}", f"expected 'hold' or 'path/to/file.py:ClassName', got {text!r}"
        return None


@dataclass(frozen=True)
class Scenario(Generic[P]):
    """A validated scenario: the common keys, the task's own typed parameters, and the file it came from."""

    common: Common
    params: P
    source: Path
    overrides: tuple[str, ...] = ()  # the ``--set KEY=VALUE`` changes applied to the file, in order

    @property
    def name(self) -> str:
        """The scenario's name (the file stem unless the file says otherwise)."""
        return self.common.name

    @property
    def seed(self) -> int:
        """The scenario's seed."""
        return self.common.seed

    def with_params(self, params: Any) -> Scenario[Any]:
        """A copy with other task parameters (e.g. one row of a sweep)."""
        return dataclasses.replace(self, params=params)
