"""What a sweep runs: a base scenario, the grid (each key a scenario key with its values), the seeds, and the
runs they make, each a list of ``--set`` overrides validated exactly as ``run-scenario --set`` is.

A campaign is a file under ``scenarios/campaigns/``: a base scenario's name, overrides for every run, the
grid, the seeds and the metric to plot (``run-sweep --list`` shows them).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dezniro import tasks
from dezniro.errors import ScenarioError
from dezniro.paths import SCENARIOS_DIR
from dezniro.scenario.files import find

CAMPAIGNS_DIR = SCENARIOS_DIR / "campaigns"
MAX_RUNS = 100_000
_SEEDS = re.compile(r"^\s*(-?\d+)\s*\.\.\s*(-?\d+)\s*$")


def toml_value(value: Any) -> str:
    """A value as TOML text, so a grid value goes through ``--set`` exactly as typed."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ScenarioError(f"grid value {value}: expected a finite number")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise ScenarioError(f"grid value {value!r}: expected a number, string, boolean, array or table")


def parse_grid(text: str) -> tuple[str, list[Any]]:
    """``KEY=[v1,v2,...]`` (TOML values) to (key, values)."""
    if "=" not in text:
        raise ScenarioError(f"--grid {text!r}: expected KEY=[v1,v2,...]")
    key, raw = (part.strip() for part in text.split("=", 1))
    if not key:
        raise ScenarioError(f"--grid {text!r}: no key before '='")
    try:
        values = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        raise ScenarioError(f"--grid {key}: expected a TOML array of values, e.g. {key}=[1.0, 2.0], got {raw!r}") \
            from None
    if not isinstance(values, list):
        raise ScenarioError(f"--grid {key}: expected an array of values in [...], got {raw!r}")
    if not values:
        raise ScenarioError(f"--grid {key}: the array is empty; give at least one value")
    return key, values


def parse_seeds(text: str) -> tuple[int, ...]:
    """``A..B`` (both included) to the seeds A, A+1, ..., B."""
    match = _SEEDS.match(text)
    if match is None:
        raise ScenarioError(f"--seeds {text!r}: expected A..B, e.g. 0..99 (both included)")
    a, b = int(match.group(1)), int(match.group(2))
    if a < 0:
        raise ScenarioError(f"--seeds {text}: seeds start at 0")
    if b < a:
        raise ScenarioError(f"--seeds {text}: B = {b} is below A = {a}")
    if b - a + 1 > MAX_RUNS:
        raise ScenarioError(f"--seeds {text}: {b - a + 1} seeds; at most {MAX_RUNS}")
    return tuple(range(a, b + 1))


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its number, its grid values, seed, and the overrides that make it."""

    index: int
    values: tuple[tuple[str, Any], ...]
    seed: int | None
    overrides: tuple[str, ...]

    @property
    def folder(self) -> str:
        return f"run-{self.index:05d}"


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep: the base scenario file, overrides for every run, the grid, the seeds and the runs."""

    name: str
    base: Path
    common: tuple[str, ...]
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    seeds: tuple[int, ...] | None
    metric: str | None
    description: str = ""
    runs: tuple[Run, ...] = field(default=())

    @property
    def keys(self) -> list[str]:
        return [k for k, _ in self.grid]

    def run_hash(self, run: Run) -> str:
        """The content hash a finished run's folder keeps: the base file's text, the overrides, the seed."""
        payload = json.dumps({"file": self.base.read_text(encoding="utf-8"), "overrides": list(run.overrides)},
                             sort_keys=True)
        return hashlib.sha256(payload.encode()).hexdigest()


def make_plan(name_or_path: str, grid: Sequence[str] = (), seeds: str | None = None, common: Sequence[str] = (),
              metric: str | None = None) -> SweepPlan:
    """The sweep of a scenario (or a campaign's name): every run's overrides validated before anything runs.

    Raises:
        ScenarioError: one line naming the key, the value or the file.
    """
    campaign = campaign_files().get(name_or_path)
    description = ""
    if campaign is not None:
        spec = read_campaign(campaign)
        base_name, description = spec["base"], spec.get("description", "")
        common = [*spec.get("set", []), *common]
        grid = [*(f"{k}={toml_value(v)}" for k, v in spec.get("grid", {}).items()), *grid]
        seeds = seeds if seeds is not None else spec.get("seeds")
        metric = metric or spec.get("metric")
        name = campaign.stem
    else:
        base_name, name = name_or_path, Path(name_or_path).stem
    base = find(base_name)
    parsed: dict[str, list[Any]] = {}
    for text in grid:
        key, values = parse_grid(text)
        if key in parsed:
            raise ScenarioError(f"--grid {key}: given twice")
        if key == "seed":
            raise ScenarioError("--grid seed: use --seeds A..B for seeds")
        parsed[key] = values
    seed_list = parse_seeds(seeds) if seeds is not None else None
    if not parsed and seed_list is None:
        raise ScenarioError("an empty sweep: give at least one --grid KEY=[...] or --seeds A..B")
    scenario = tasks.load(str(base), list(common))  # the base with the common overrides must be valid alone
    if tasks.is_sweep(scenario):
        raise ScenarioError(f"{base}: task '{scenario.common.task}' is already a sweep; sweep one of its runs")
    keys = list(parsed)
    points = list(itertools.product(*(parsed[k] for k in keys)))
    total = len(points) * (len(seed_list) if seed_list is not None else 1)
    if total > MAX_RUNS:
        raise ScenarioError(f"the sweep has {total} runs; at most {MAX_RUNS}")
    runs: list[Run] = []
    for point in points:
        point_overrides = [f"{k}={toml_value(v)}" for k, v in zip(keys, point)]
        tasks.load(str(base), [*common, *point_overrides])  # validated exactly as --set is, before anything runs
        for seed in seed_list if seed_list is not None else (None,):
            overrides = [*common, *point_overrides] + ([f"seed={seed}"] if seed is not None else [])
            runs.append(Run(len(runs), tuple(zip(keys, point)), seed, tuple(overrides)))
    if metric is not None and not tasks.task_of(scenario).reports(metric):
        raise ScenarioError(f"--metric {metric}: not a metric of task '{scenario.common.task}'")
    if metric is None and scenario.common.success:
        metric = scenario.common.success[0].metric
    return SweepPlan(name=name, base=base, common=tuple(common), grid=tuple((k, tuple(parsed[k])) for k in keys),
                     seeds=seed_list, metric=metric, description=description or scenario.common.description,
                     runs=tuple(runs))


def campaign_files() -> dict[str, Path]:
    """The shipped campaigns, by name."""
    return {p.stem: p for p in sorted(CAMPAIGNS_DIR.glob("*.toml"))}


_CAMPAIGN_KEYS = {"description": str, "base": str, "set": list, "grid": dict, "seeds": str, "metric": str}


def read_campaign(path: Path) -> dict[str, Any]:
    """A campaign file's keys, checked: ``base`` (a scenario), ``set``, ``[grid]``, ``seeds``, ``metric``."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise ScenarioError(f"{path}: cannot read: {err}") from None
    for key, value in data.items():
        if key not in _CAMPAIGN_KEYS:
            raise ScenarioError(f"{path}: key '{key}': unknown; valid keys: {', '.join(_CAMPAIGN_KEYS)}")
        if not isinstance(value, _CAMPAIGN_KEYS[key]):
            raise ScenarioError(f"{path}: key '{key}': expected a {_CAMPAIGN_KEYS[key].__name__}")
    if "base" not in data:
        raise ScenarioError(f"{path}: key 'base': missing (the scenario every run starts from)")
    return data


def describe_campaign(path: Path) -> str:
    """A campaign's description and size, for ``--list``."""
    spec = read_campaign(path)
    sizes = [len(v) if isinstance(v, list) else 1 for v in spec.get("grid", {}).values()]
    runs = math.prod(sizes) if sizes else 1
    if "seeds" in spec:
        runs *= len(parse_seeds(spec["seeds"]))
    return f"{spec.get('description', '')} ({runs} runs of {spec['base']})"
