"""The planning lab's comparison of driven paths (``task = "drive-compare"``): several drive scenarios on one
map and query, each planned and driven in MuJoCo, ranked by time to goal, with the lab's claims checked.

The lab chose its second waypoint set because fewer, gentler turns got the robot to the goal sooner ("the robot
was typically very slow in changing directions"). A claim names the drive that should be faster and the one it
should beat; MuJoCo's measurement agrees or it does not. Every drive is exactly a scenario a person could run
alone; they run in parallel processes. Outputs: ``drive_compare.md``, ``drive_compare.csv``,
``drive_compare.png``.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from dezniro import plots
from dezniro.errors import DezniroError, ScenarioError
from dezniro.io import write_text_atomic
from dezniro.scenario import Scenario, beside
from dezniro.scenario import load as load_scenario
from dezniro.tasks.base import HEADLESS, Metrics, RunContext, TaskResult, simulate
from dezniro.tasks.base import table_cell as cell
from dezniro.tasks.drive import DriveParams, DriveTask, NoPath
from dezniro.tasks.plan import cspace_of
from dezniro.workers.backends import LocalBackend, available_cpus

# What the table shows of each drive, and the per-drive metrics (``drive_<i>_<name>``).
DRIVE_METRICS = ("path_found", "path_length_m", "driven_length_m", "time_to_goal_s", "time_beyond_cruise_s",
                 "sharp_turns", "peak_yaw_rate_rad_s", "driven_min_clearance_m", "base_obstacle_contacts",
                 "goal_error_m", "reached_goal")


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


@dataclass
class Driven:
    """One drive's outcome: its metrics, the planned path and the base's track [m]."""

    metrics: Metrics
    planned: NDArray[np.float64]
    track: NDArray[np.float64]
    reason: str | None = None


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


def _drive(sc: Scenario[DriveParams]) -> Driven:
    """Plan and drive one scenario headless."""
    task = DriveTask()
    plan, grid = task.plan(sc)
    try:
        setup = task.setup(sc, (plan, grid))
    except NoPath as err:
        metrics: Metrics = {**plan.metrics, "reached_goal": False}
        return Driven(metrics, np.zeros((0, 2)), np.zeros((0, 2)), str(err))
    arrays = simulate(setup, sc, HEADLESS)
    metrics = task.measure(sc, setup, arrays)
    return Driven(metrics, plan.path, arrays["pos/base/center"][:, :2].copy(), task.where(metrics, arrays))


def _time(d: Driven) -> float:
    t = d.metrics.get("time_to_goal_s")
    return float(t) if isinstance(t, (int, float)) and d.metrics.get("reached_goal") else float("inf")


class DriveCompareTask:
    """``task = "drive-compare"``."""

    name: ClassVar[str] = "drive-compare"
    sweep: ClassVar[bool] = True  # many runs, each headless: nothing single to watch live
    Params: ClassVar[type] = DriveCompareParams

    def validate(self, scenario: Scenario[DriveCompareParams]) -> None:
        drives = drive_scenarios(scenario)
        names = [sc.name for sc in drives]
        for k, claim in enumerate(scenario.params.claims):
            for key in ("faster", "slower"):
                if getattr(claim, key) not in names:
                    raise ScenarioError(f"{scenario.source}: key 'claims[{k}].{key}': expected one of the drives "
                                        f"({', '.join(names)}), got {getattr(claim, key)!r}")

    def metric_names(self, scenario: Scenario[DriveCompareParams]) -> set[str]:
        names = {"drives", "drives_reached_goal", "drives_touching", "fastest", "claims_agreeing",
                 "claims_disagreeing"}
        for i in range(1, len(scenario.params.drives) + 1):
            names |= {f"drive_{i}_{m}" for m in DRIVE_METRICS} | {f"drive_{i}_rank"}
        for k in range(1, len(scenario.params.claims) + 1):
            names |= {f"claim_{k}_agrees", f"claim_{k}_margin_s", f"claim_{k}_from_turning_s"}
        return names

    def run(self, scenario: Scenario[DriveCompareParams], ctx: RunContext) -> TaskResult:
        p = scenario.params
        drives = drive_scenarios(scenario)
        backend = LocalBackend(min(p.jobs or ctx.jobs or available_cpus(), len(drives)))
        try:
            results: list[Driven] = backend.map(_drive, drives)
        finally:
            backend.close()
        if ctx.progress is not None:
            ctx.progress(1.0)
        names = [sc.name for sc in drives]
        order = sorted(range(len(drives)), key=lambda i: (_time(results[i]), i))
        metrics: Metrics = {"drives": len(drives)}
        for rank, i in enumerate(order, start=1):
            for key in DRIVE_METRICS:
                metrics[f"drive_{i + 1}_{key}"] = results[i].metrics.get(key)
            metrics[f"drive_{i + 1}_rank"] = rank
        metrics["drives_reached_goal"] = sum(bool(r.metrics.get("reached_goal")) for r in results)
        metrics["drives_touching"] = sum(bool(r.metrics.get("base_obstacle_contacts")) for r in results)
        metrics["fastest"] = names[order[0]] if np.isfinite(_time(results[order[0]])) else None
        verdicts = []
        for k, claim in enumerate(p.claims, start=1):
            fast, slow = results[names.index(claim.faster)], results[names.index(claim.slower)]
            both = np.isfinite(_time(fast)) and np.isfinite(_time(slow))
            metrics[f"claim_{k}_agrees"] = bool(_time(fast) < _time(slow)) if both else None
            metrics[f"claim_{k}_margin_s"] = round(_time(slow) - _time(fast), 9) if both else None
            # The part of the margin not explained by the tracks' lengths at cruise speed: turning and slowing.
            metrics[f"claim_{k}_from_turning_s"] = (
                float(slow.metrics["time_beyond_cruise_s"]) - float(fast.metrics["time_beyond_cruise_s"])  # type: ignore[arg-type]
                if both else None)
            verdicts.append(metrics[f"claim_{k}_agrees"])
        metrics["claims_agreeing"] = sum(v is True for v in verdicts)
        metrics["claims_disagreeing"] = sum(v is False for v in verdicts)
        files: list[str] = []
        if ctx.out_dir is not None:
            files += write_tables(ctx, names, results, order, p.claims, metrics)
            original, _ = cspace_of(drives[0].params, drives[0].source)
            files.append(plots.plot_drive_compare(
                original, [(_label(names[i], results[i]), results[i].track) for i in order if len(results[i].track)],
                ctx.out_dir))
        best = names[order[0]]
        summary = (f"{len(drives)} drives in physics, {metrics['drives_reached_goal']} reached the goal; fastest: "
                   f"{best} ({cell(results[order[0]].metrics.get('time_to_goal_s'))} s); "
                   f"{metrics['claims_disagreeing']} of the lab's claims contradicted: see drive_compare.md")
        failed = [f"{names[i]}: {r.reason}" for i, r in enumerate(results) if r.reason]
        return TaskResult(metrics=metrics, files=files, summary=summary, hint="; ".join(failed) or None,
                          sim_time_s=sum(sc.params.duration_s for sc in drives))


def _label(name: str, d: Driven) -> str:
    t = d.metrics.get("time_to_goal_s")
    return f"{name}: {cell(t, digits=1)} s" if d.metrics.get("reached_goal") else f"{name}: goal not reached"


def write_tables(ctx: RunContext, names: list[str], results: list[Driven], order: list[int],
                 claims: tuple[Claim, ...], metrics: Metrics) -> list[str]:
    """``drive_compare.csv`` (every drive's measures) and ``drive_compare.md`` (ranked by time to goal, then the
    lab's claims judged)."""
    assert ctx.out_dir is not None
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["rank", "drive", *DRIVE_METRICS, "where_it_went_wrong"])
    md = ["| rank | drive | planned [m] | driven [m] | time to goal [s] | of which beyond cruise [s] | turns > 30° "
          "| peak yaw rate [rad/s] | driven clearance [m] | contacts | goal error [m] |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for rank, i in enumerate(order, start=1):
        m = results[i].metrics
        writer.writerow([rank, names[i], *(m.get(k) for k in DRIVE_METRICS), results[i].reason or ""])
        md.append(f"| {rank} | `{names[i]}` | {cell(m.get('path_length_m'))} | {cell(m.get('driven_length_m'))} "
                  f"| {cell(m.get('time_to_goal_s')) if m.get('reached_goal') else 'not reached'} "
                  f"| {cell(m.get('time_beyond_cruise_s'))} | {cell(m.get('sharp_turns'))} "
                  f"| {cell(m.get('peak_yaw_rate_rad_s'))} "
                  f"| {cell(m.get('driven_min_clearance_m'), digits=3)} | {cell(m.get('base_obstacle_contacts'))} "
                  f"| {cell(m.get('goal_error_m'), digits=3)} |")
    if claims:
        md += ["", "| the lab's claim | faster | slower | margin [s] | of it from turning and slowing [s] | MuJoCo |",
               "|---|---|---|---|---|---|"]
        for k, c in enumerate(claims, start=1):
            agrees = metrics[f"claim_{k}_agrees"]
            verdict = "not measured (a drive did not reach the goal)" if agrees is None else (
                "agrees" if agrees else "**disagrees**")
            md.append(f"| {c.lab or 'not recorded'} | `{c.faster}` | `{c.slower}` "
                      f"| {cell(metrics[f'claim_{k}_margin_s'])} | {cell(metrics[f'claim_{k}_from_turning_s'])} "
                      f"| {verdict} |")
    write_text_atomic(ctx.out_dir / "drive_compare.csv", buf.getvalue())
    write_text_atomic(ctx.out_dir / "drive_compare.md", "\n".join(md) + "\n")
    return ["drive_compare.csv", "drive_compare.md"]
