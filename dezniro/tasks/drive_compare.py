"""The planning lab's comparison of driven paths (``task = "drive-compare"``): several drive scenarios on one
map and query, each planned and driven in MuJoCo, ranked by time to goal, with the lab's claims checked.

The lab chose its second waypoint set because fewer, gentler turns got the robot to the goal sooner ("the robot
was typically very slow in changing directions"). A claim names the drive that should be faster and the one it
should beat; MuJoCo's measurement agrees or it does not. Every drive is exactly a scenario a person could run
alone; the runner runs them (on local workers,
as every sweep's rows). Outputs: ``drive_compare.md``, ``drive_compare.csv``,
``drive_compare.svg``.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from dezniro import plots
from dezniro.errors import DezniroError, ScenarioError
from dezniro.io import write_text_atomic
from dezniro.metrics.record import MetricsRecord, family
from dezniro.plan.grid import OccupancyMap
from dezniro.scenario import Scenario, beside
from dezniro.scenario import load as load_scenario
from dezniro.tasks.base import Measured, Outcome, RowRun, SimulatedTask, SweepTask
from dezniro.tasks.base import table_cell as cell
from dezniro.tasks.drive import DriveMetrics, DriveParams, DriveTask
from dezniro.tasks.plan import Planned, cspace_of


@dataclass(frozen=True)
class DriveRowMetrics(MetricsRecord):
    """What the table shows of each drive (``drive_<i>_<name>``; None where the drive has no such measure:
    no path, or a simulation that diverged), and its rank by time to goal."""

    path_found: bool | None
    path_length_m: float | None
    driven_length_m: float | None
    time_to_goal_s: float | None
    time_beyond_cruise_s: float | None
    sharp_turns: int | None
    peak_yaw_rate_rad_s: float | None
    driven_min_clearance_m: float | None
    base_obstacle_contacts: int | None
    goal_error_m: float | None
    reached_goal: bool | None
    rank: int


COLUMNS = tuple(f.name for f in dataclasses.fields(DriveRowMetrics) if f.name != "rank")  # the tables' columns


@dataclass(frozen=True)
class ClaimMetrics(MetricsRecord):
    """One of the lab's claims judged: whether MuJoCo agrees, by how much the faster drive wins [s], and the
    part of that not explained by the tracks' lengths at cruise speed (turning and slowing) [s]; None when a
    drive did not reach the goal."""

    agrees: bool | None
    margin_s: float | None
    from_turning_s: float | None


@dataclass(frozen=True)
class DriveCompareMetrics(MetricsRecord):
    """The comparison's metrics."""

    drives: int
    drives_reached_goal: int
    drives_touching: int
    fastest: str | None
    claims_agreeing: int
    claims_disagreeing: int
    drive: Mapping[str, DriveRowMetrics] = family("drive_{}_")
    claim: Mapping[str, ClaimMetrics] = family("claim_{}_")


@dataclass(frozen=True)
class Claim:
    """One of the lab's claims: ``faster`` reaches the goal sooner than ``slower`` (drive names), in its words."""

    faster: str
    slower: str
    lab: str = ""


@dataclass(frozen=True, kw_only=True)
class DriveCompareParams:
    """The comparison's keys: the drives (scenario names or paths), the lab's claims, and the worker count."""

    drives: tuple[str, ...] = field(metadata={"min_len": 2})
    claims: tuple[Claim, ...] = ()
    jobs: int = field(default=0, metadata={"min": 0, "max": 64})


@dataclass(frozen=True)
class Driven:
    """One drive's outcome: its metrics (None: its simulation diverged), the planned path and the base's track
    [m], and what went wrong."""

    metrics: DriveMetrics | None
    planned: NDArray[np.float64]
    track: NDArray[np.float64]
    reason: str | None = None


@dataclass(frozen=True)
class DriveTable:
    """What the comparison's files show: the drives' names, outcomes and order by time to goal, and the map."""

    names: tuple[str, ...]
    results: tuple[Driven, ...]
    order: tuple[int, ...]
    original: OccupancyMap


def drive_scenarios(scenario: Scenario[DriveCompareParams]) -> list[Scenario[DriveParams]]:
    """Each drive, loaded and validated as a drive scenario; they must share the map and the query."""
    out: list[Scenario[DriveParams]] = []
    for i, name in enumerate(scenario.params.drives):
        try:
            sc = load_scenario(beside(scenario.source, name), (), {DriveTask.name: DriveTask()})
        except DezniroError as err:
            raise ScenarioError(f"{scenario.source}: key 'drives[{i}]': {err}") from err
        if out and (sc.params.map, sc.params.query) != (out[0].params.map, out[0].params.query):
            raise ScenarioError(f"{scenario.source}: key 'drives[{i}]': '{name}' has another map or query than "
                                f"'{scenario.params.drives[0]}'; a comparison drives one query on one map")
        out.append(sc)
    return out


def driven(run: RowRun) -> Driven:
    """A drive's outcome from its run."""
    m = run.measured.metrics if run.measured is not None else None
    planned: Planned | None = run.state
    path = planned.plan.path if planned is not None and len(planned.plan.path) else np.zeros((0, 2))
    track = run.log["pos/base/center"][:, :2].copy() if run.log else np.zeros((0, 2))
    reason = run.measured.hint if run.measured is not None else run.failure
    return Driven(m, path, track, reason)


def _time(d: Driven) -> float:
    m = d.metrics
    return float(m.time_to_goal_s) if m is not None and m.reached_goal and m.time_to_goal_s is not None else math.inf


def row_of(d: Driven, rank: int) -> DriveRowMetrics:
    """The table's measures of one drive."""
    m = d.metrics
    return DriveRowMetrics(
        path_found=m.plan.path_found if m else None, path_length_m=m.plan.path_length_m if m else None,
        driven_length_m=m.driven_length_m if m else None, time_to_goal_s=m.time_to_goal_s if m else None,
        time_beyond_cruise_s=m.time_beyond_cruise_s if m else None, sharp_turns=m.sharp_turns if m else None,
        peak_yaw_rate_rad_s=m.peak_yaw_rate_rad_s if m else None,
        driven_min_clearance_m=m.driven_min_clearance_m if m else None,
        base_obstacle_contacts=m.base_obstacle_contacts if m else None, goal_error_m=m.goal_error_m if m else None,
        reached_goal=m.reached_goal if m else None, rank=rank)


class DriveCompareTask(SweepTask[DriveCompareParams, DriveTable, DriveCompareMetrics], name="drive-compare"):
    """``task = "drive-compare"``."""

    row_task: ClassVar[SimulatedTask[Any, Any, Any]] = DriveTask()

    def validate(self, scenario: Scenario[DriveCompareParams]) -> None:
        drives = drive_scenarios(scenario)
        names = [sc.name for sc in drives]
        for k, claim in enumerate(scenario.params.claims):
            for key, value in (("faster", claim.faster), ("slower", claim.slower)):
                if value not in names:
                    raise ScenarioError(f"{scenario.source}: key 'claims[{k}].{key}': expected one of the drives "
                                        f"({', '.join(names)}), got {value!r}")

    def rows(self, scenario: Scenario[DriveCompareParams]) -> list[Scenario[Any]]:
        return list(drive_scenarios(scenario))

    def jobs(self, scenario: Scenario[DriveCompareParams]) -> int:
        return scenario.params.jobs

    def combine(self, scenario: Scenario[DriveCompareParams],
                rows: Sequence[RowRun]) -> tuple[DriveTable, Measured[DriveCompareMetrics]]:
        p = scenario.params
        drives = self.rows(scenario)
        names = [sc.name for sc in drives]
        results = [driven(r) for r in rows]
        order = sorted(range(len(results)), key=lambda i: (_time(results[i]), i))
        ranks = {i: rank for rank, i in enumerate(order, start=1)}
        claims: dict[str, ClaimMetrics] = {}
        for k, claim in enumerate(p.claims, start=1):
            fast, slow = results[names.index(claim.faster)], results[names.index(claim.slower)]
            both = math.isfinite(_time(fast)) and math.isfinite(_time(slow))
            # The part of the margin not explained by the tracks' lengths at cruise speed: turning and slowing.
            turning = None
            if both and fast.metrics is not None and slow.metrics is not None:
                turning = (slow.metrics.time_beyond_cruise_s or 0.0) - (fast.metrics.time_beyond_cruise_s or 0.0)
            claims[str(k)] = ClaimMetrics(bool(_time(fast) < _time(slow)) if both else None,
                                          round(_time(slow) - _time(fast), 9) if both else None, turning)
        verdicts = [c.agrees for c in claims.values()]
        metrics = DriveCompareMetrics(
            drives=len(results),
            drives_reached_goal=sum(bool(r.metrics and r.metrics.reached_goal) for r in results),
            drives_touching=sum(bool(r.metrics and r.metrics.base_obstacle_contacts) for r in results),
            fastest=names[order[0]] if math.isfinite(_time(results[order[0]])) else None,
            claims_agreeing=sum(v is True for v in verdicts),
            claims_disagreeing=sum(v is False for v in verdicts),
            drive={str(i + 1): row_of(results[i], ranks[i]) for i in range(len(results))},
            claim=claims,
        )
        failed = [f"{names[i]}: {r.reason}" for i, r in enumerate(results) if r.reason]
        original = cspace_of(drives[0].params, scenario.source)[0]
        table = DriveTable(tuple(names), tuple(results), tuple(order), original)
        return table, Measured(metrics, hint="; ".join(failed) or None)

    def summary(self, params: DriveCompareParams, metrics: DriveCompareMetrics) -> str:
        first = next(i for i, r in metrics.drive.items() if r.rank == 1)
        name = metrics.fastest or Path(params.drives[int(first) - 1]).stem
        return (f"{metrics.drives} drives in physics, {metrics.drives_reached_goal} reached the goal; fastest: "
                f"{name} ({cell(metrics.drive[first].time_to_goal_s)} s); "
                f"{metrics.claims_disagreeing} of the lab's claims contradicted: see drive_compare.md")

    def write_files(self, params: DriveCompareParams, out_dir: Path,
                    outcome: Outcome[Any, DriveCompareMetrics]) -> list[str]:
        table = outcome.state
        assert isinstance(table, DriveTable)
        names, results, order = list(table.names), list(table.results), list(table.order)
        files = write_tables(out_dir, names, results, order, params.claims, outcome.measured.metrics)
        return files + [plots.plot_drive_compare(
            table.original, [(_label(names[i], results[i]), results[i].track) for i in order
                             if len(results[i].track)], out_dir)]


def _label(name: str, d: Driven) -> str:
    m = d.metrics
    if m is not None and m.reached_goal:
        return f"{name}: {cell(m.time_to_goal_s, digits=1)} s"
    return f"{name}: goal not reached"


def write_tables(out_dir: Path, names: list[str], results: list[Driven], order: list[int],
                 claims: tuple[Claim, ...], metrics: DriveCompareMetrics) -> list[str]:
    """``drive_compare.csv`` (every drive's measures) and ``drive_compare.md`` (ranked by time to goal, then the
    lab's claims judged)."""
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["rank", "drive", *COLUMNS, "where_it_went_wrong"])
    md = ["| rank | drive | planned [m] | driven [m] | time to goal [s] | of which beyond cruise [s] | turns > 30° "
          "| peak yaw rate [rad/s] | driven clearance [m] | contacts | goal error [m] |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for rank, i in enumerate(order, start=1):
        r = metrics.drive[str(i + 1)]
        row = r.flat()
        writer.writerow([rank, names[i], *(row[k] for k in COLUMNS), results[i].reason or ""])
        md.append(f"| {rank} | `{names[i]}` | {cell(r.path_length_m)} | {cell(r.driven_length_m)} "
                  f"| {cell(r.time_to_goal_s) if r.reached_goal else 'not reached'} "
                  f"| {cell(r.time_beyond_cruise_s)} | {cell(r.sharp_turns)} | {cell(r.peak_yaw_rate_rad_s)} "
                  f"| {cell(r.driven_min_clearance_m, digits=3)} | {cell(r.base_obstacle_contacts)} "
                  f"| {cell(r.goal_error_m, digits=3)} |")
    if claims:
        md += ["", "| the lab's claim | faster | slower | margin [s] | of it from turning and slowing [s] | MuJoCo |",
               "|---|---|---|---|---|---|"]
        for k, c in enumerate(claims, start=1):
            judged = metrics.claim[str(k)]
            verdict = "not measured (a drive did not reach the goal)" if judged.agrees is None else (
                "agrees" if judged.agrees else "**disagrees**")
            md.append(f"| {c.lab or 'not recorded'} | `{c.faster}` | `{c.slower}` "
                      f"| {cell(judged.margin_s)} | {cell(judged.from_turning_s)} | {verdict} |")
    write_text_atomic(out_dir / "drive_compare.csv", buf.getvalue())
    write_text_atomic(out_dir / "drive_compare.md", "\n".join(md) + "\n")
    return ["drive_compare.csv", "drive_compare.md"]
