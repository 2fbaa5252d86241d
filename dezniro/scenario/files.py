"""Scenario files on disk: finding them, reading TOML, ``--set`` overrides, and validation against a task.

``load`` takes the task registry as an argument, so this package imports no task (the tasks import it):
``dezniro.tasks.load`` is the call that binds the two.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar, Protocol

from dezniro.errors import ScenarioError
from dezniro.paths import SCENARIOS_DIR
from dezniro.scenario.schema import Common, Scenario
from dezniro.scenario.validate import from_dict


class MetricNames(Protocol):
    """A task's metrics record class, as loading sees it: what a criterion may name."""

    def reports(self, name: str) -> bool:
        """True if ``name`` is one of the metrics."""
        ...

    def described(self) -> str:
        """The names for an error message."""
        ...


class TaskKind(Protocol):
    """What loading needs of a task: its name, its parameter dataclass, its metrics, and its checks."""

    name: ClassVar[str]
    Params: ClassVar[type[Any]]
    Metrics: ClassVar[Any]  # a MetricNames: the task's metrics record class

    def validate(self, scenario: Scenario[Any]) -> None:
        """Check what the dataclasses cannot (targets reachable, names exist); raise an InputError."""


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
    except RecursionError:
        raise ScenarioError(f"--set {key}: the value is nested too deeply to be a scenario value") from None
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


def read(path: Path, overrides: Sequence[str] = ()) -> dict[str, Any]:
    """The raw TOML data of a scenario file with the overrides applied."""
    source = str(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{source}: malformed TOML: {err}") from err
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(f"{source}: cannot read: {err}") from err
    except RecursionError:
        raise ScenarioError(f"{source}: nested too deeply to be a scenario file (arrays or tables thousands "
                            "deep)") from None
    for text in overrides:
        parts, value = parse_override(text)
        apply_override(data, parts, value, source)
    data.setdefault("name", path.stem)
    return data


def beside(source: Path, name: str) -> str:
    """A scenario another file names: the file of that name beside ``source`` if there is one, else the name
    as it is (a shipped scenario, or a path)."""
    here = source.parent / f"{name}.toml"
    return str(here) if not name.endswith(".toml") and here.is_file() else name


def load(name_or_path: str, overrides: Sequence[str], tasks: Mapping[str, TaskKind]) -> Scenario[Any]:
    """Read, override and validate a scenario file against the task it names.

    Raises:
        ScenarioError: one line naming the file, the key and what was expected.
    """
    path = find(name_or_path)
    source = str(path)
    data = read(path, overrides)
    task_name = data.get("task")
    if not isinstance(task_name, str) or task_name not in tasks:
        raise ScenarioError(f"{source}: key 'task': expected one of {', '.join(tasks)}, got {task_name!r}")
    task = tasks[task_name]
    common_keys = {f.name for f in dataclasses.fields(Common)}
    param_keys = {f.name for f in dataclasses.fields(task.Params)}
    unknown = sorted(set(data) - common_keys - param_keys)
    if unknown:
        raise ScenarioError(
            f"{source}: key '{unknown[0]}': unknown key for task '{task_name}' (it does not read it); "
            f"valid top-level keys: {', '.join(sorted(common_keys | param_keys))}"
        )
    common = from_dict(Common, {k: v for k, v in data.items() if k in common_keys}, source)
    params = from_dict(task.Params, {k: v for k, v in data.items() if k in param_keys}, source)
    scenario: Scenario[Any] = Scenario(common=common, params=params, source=path, overrides=tuple(overrides))
    task.validate(scenario)
    metrics: MetricNames = task.Metrics
    for i, crit in enumerate(common.success):
        if not metrics.reports(crit.metric):
            raise ScenarioError(
                f"{source}: key 'success[{i}].metric': unknown metric '{crit.metric}' for task '{task_name}'; "
                f"valid: {metrics.described()}"
            )
    return scenario


def describe(path: Path) -> str:
    """A scenario's one-line description, without validating it (for ``--list``)."""
    try:
        data: Mapping[str, Any] = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, OSError, UnicodeDecodeError, RecursionError) as err:
        return f"(unreadable: {err})"
    return str(data.get("description", ""))
