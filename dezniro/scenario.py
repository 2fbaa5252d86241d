"""Scenario files: TOML in ``scenarios/``, parsed into frozen dataclasses and validated before anything runs.

A scenario file has common top-level keys (``description``, ``task``, ``seed``, ``duration_s``,
``control_dt_s``), the tables ``[model]``, ``[video]``, ``[[success]]``, ``[expect]`` and ``[ci]``, and the
sections its task defines (for the arm: ``[controller]`` and ``[targets]``). ``--set dotted.key=value``
overrides are applied to the raw data, so they are validated exactly like the file.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dezniro.config import from_dict
from dezniro.errors import ScenarioError
from dezniro.paths import SCENARIOS_DIR
from dezniro.sim.model import ModelConfig
from dezniro.sim.video import VideoConfig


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

    duration_s: float | None = field(default=None, metadata={"gt": 0.0})


@dataclass(frozen=True)
class Common:
    """The keys every scenario file has. ``duration_s``, ``control_dt_s`` and ``[model]`` are required by
    the tasks that simulate (a planning-only scenario has none)."""

    description: str
    task: str
    duration_s: float = field(default=0.0, metadata={"gt": 0.0, "max": 3600.0, "unit": "s"})
    control_dt_s: float = field(default=0.0, metadata={"gt": 0.0, "max": 1.0, "unit": "s"})
    model: ModelConfig | None = None
    name: str = ""
    seed: int = field(default=0, metadata={"min": 0})
    video: VideoConfig = VideoConfig()
    success: tuple[Criterion, ...] = ()
    expect: Expect = Expect()
    ci: CiConfig = CiConfig()


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: the common keys, the task's own parameters, and the file it came from."""

    common: Common
    params: Any
    source: Path

    @property
    def name(self) -> str:
        """The scenario's name (the file stem unless the file says otherwise)."""
        return self.common.name


def scenario_files() -> dict[str, Path]:
    """Every scenario shipped in ``scenarios/``, by name."""
    return {p.stem: p for p in sorted(SCENARIOS_DIR.glob("*.toml"))}


def find(name_or_path: str) -> Path:
    """A scenario file from a shipped name or a path; an unknown name lists the valid ones."""
    as_path = Path(name_or_path)
    if as_path.suffix == ".toml" or as_path.exists():
        if not as_path.is_file():
            raise ScenarioError(f"{name_or_path}: no such scenario file")
        return as_path
    files = scenario_files()
    if name_or_path not in files:
        raise ScenarioError(f"unknown scenario '{name_or_path}'; valid names: {', '.join(files)}")
    return files[name_or_path]


def parse_override(text: str) -> tuple[list[str], Any]:
    """``dotted.key=value`` to (key parts, value); the value is read as TOML, else kept as a string."""
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected dotted.key=value")
    key, raw = text.split("=", 1)
    parts = [p for p in key.strip().split(".")]
    if not all(parts):
        raise ScenarioError(f"--set {text!r}: empty key part in '{key}'")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return parts, value


def apply_override(data: dict[str, Any], parts: Sequence[str], value: Any, source: str) -> None:
    """Set a dotted key in raw scenario data; integer parts index arrays (``success.0.max``)."""
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            node = _index(node, part, where, source)
        else:
            node = node.setdefault(part, {})
        if not isinstance(node, (dict, list)):
            raise ScenarioError(f"{source}: key '{where}': --set cannot go inside a {type(node).__name__}")
    last = parts[-1]
    if isinstance(node, list):
        node[_index_pos(node, last, ".".join(parts), source)] = value
    else:
        node[last] = value


def _index_pos(node: list[Any], part: str, where: str, source: str) -> int:
    if not part.isdigit() or int(part) >= len(node):
        raise ScenarioError(f"{source}: key '{where}': expected an index below {len(node)}")
    return int(part)


def _index(node: list[Any], part: str, where: str, source: str) -> Any:
    return node[_index_pos(node, part, where, source)]


def load(name_or_path: str, overrides: Sequence[str] = ()) -> Scenario:
    """Read, override and validate a scenario file.

    Raises:
        ScenarioError: one line naming the file, the key and what was expected.
    """
    from dezniro.tasks import TASKS  # the tasks import the scenario types

    path = find(name_or_path)
    source = str(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{source}: malformed TOML: {err}") from err
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(f"{source}: cannot read: {err}") from err
    for text in overrides:
        parts, value = parse_override(text)
        apply_override(data, parts, value, source)
    data.setdefault("name", path.stem)
    task_name = data.get("task")
    if task_name not in TASKS:
        raise ScenarioError(f"{source}: key 'task': expected one of {', '.join(TASKS)}, got {task_name!r}")
    task = TASKS[task_name]
    common_keys = {f.name for f in dataclasses.fields(Common)}
    param_keys = {f.name for f in dataclasses.fields(task.Params)}
    unknown = sorted(set(data) - common_keys - param_keys)
    if unknown:
        raise ScenarioError(
            f"{source}: key '{unknown[0]}': unknown key; valid top-level keys for task '{task_name}': "
            f"{', '.join(sorted(common_keys | param_keys))}"
        )
    common = from_dict(Common, {k: v for k, v in data.items() if k in common_keys}, source)
    params = from_dict(task.Params, {k: v for k, v in data.items() if k in param_keys}, source)
    scenario = Scenario(common=common, params=params, source=path)
    task.validate(scenario)
    valid_metrics = task.metric_names(scenario)
    for i, crit in enumerate(common.success):
        if crit.metric not in valid_metrics:
            raise ScenarioError(
                f"{source}: key 'success[{i}].metric': unknown metric '{crit.metric}' for task '{task_name}'; "
                f"valid: {', '.join(sorted(valid_metrics))}"
            )
    return scenario


def require_simulation_keys(scenario: Scenario) -> None:
    """For tasks that simulate: ``duration_s``, ``control_dt_s`` and ``[model]`` must be in the file."""
    c = scenario.common
    for key, present in (("duration_s", c.duration_s > 0), ("control_dt_s", c.control_dt_s > 0),
                         ("model", c.model is not None)):
        if not present:
            raise ScenarioError(f"{scenario.source}: key '{key}': missing; task '{c.task}' simulates and needs it")


def with_duration(scenario: Scenario, duration_s: float) -> Scenario:
    """A copy with another duration."""
    return dataclasses.replace(scenario, common=dataclasses.replace(scenario.common, duration_s=duration_s))


def describe(path: Path) -> str:
    """A scenario's one-line description, without validating it (for ``--list``)."""
    try:
        data: Mapping[str, Any] = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, OSError) as err:
        return f"(unreadable: {err})"
    return str(data.get("description", ""))
