"""The lab's throwing table (task H): one torque scenario run once per row, each row with its own overrides,
measured in physics and judged beside the lab's verdict (``task = "torque-sweep"``).

A row is the base scenario (``base``, a ``torque`` scenario with a ``[throw]``) with ``set`` overrides in
``--set`` syntax (``force.phases.0.force_n=[0.0, -5.0, 0.0]``), so every row is exactly a scenario a person
could run alone. Rows run in parallel processes. Outputs: ``force_sweep.md`` and ``force_sweep.csv``.
MuJoCo's verdict of a row comes from its metrics: ``misses`` (the brick never touches the wall),
``hits the top`` (its first touch in the top course), ``knocks most`` (at least half the wall knocked),
``hits`` otherwise; the table says where it disagrees with the lab.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from typing import Any, ClassVar

from dezniro.errors import DezniroError, ScenarioError
from dezniro.io import write_text_atomic
from dezniro.scenario import Scenario, beside
from dezniro.scenario import load as load_scenario
from dezniro.tasks.base import HEADLESS, Metrics, RunContext, TaskResult
from dezniro.tasks.base import table_cell as cell
from dezniro.tasks.torque import TorqueParams, TorqueTask
from dezniro.workers.backends import LocalBackend, available_cpus

ROW_METRICS = ("knocked_fraction", "bricks_knocked", "wall_hit", "release_speed_m_s", "first_touch_along_m",
               "first_touch_height_m", "saturated_ticks", "arm_wall_contacts", "arm_arm_contacts",
               "arm_table_contacts", "agrees_with_lab")


@dataclass(frozen=True)
class SweepRow:
    """One row: its label, its overrides of the base scenario, and what the lab saw (``lab_knocks_most``:
    whether the lab's throw knocked most of the wall; unset when its report does not say)."""

    label: str
    set: tuple[str, ...] = ()
    lab_verdict: str = ""
    lab_knocks_most: bool | None = None


@dataclass(frozen=True, kw_only=True)
class TorqueSweepParams:
    """The sweep's keys: the base scenario, the rows, and how many worker processes (0: one per core)."""

    base: str
    rows: tuple[SweepRow, ...] = field(metadata={"min_len": 1})
    jobs: int = field(default=0, metadata={"min": 0, "max": 64})


def row_scenario(scenario: Scenario[TorqueSweepParams], row: SweepRow) -> Scenario[TorqueParams]:
    """The row's scenario: the base file with the row's overrides, loaded and validated as a torque scenario."""
    return load_scenario(beside(scenario.source, scenario.params.base), row.set, {TorqueTask.name: TorqueTask()})


def _run_row(row: Scenario[TorqueParams]) -> Metrics:
    result = TorqueTask().run(row, HEADLESS)
    return result.metrics


def mujoco_verdict(m: Metrics, wall_height_m: float, course_m: float) -> str:
    """What MuJoCo shows for a row, from its metrics."""
    if not m.get("wall_hit"):
        return "misses"
    height = m.get("first_touch_height_m")
    top = isinstance(height, float) and height >= wall_height_m - course_m
    if float(m.get("knocked_fraction") or 0.0) >= 0.5:  # type: ignore[arg-type]
        return "knocks most" + (" (first touch in the top course)" if top else "")
    return "hits the top" if top else "hits"


class TorqueSweepTask:
    """``task = "torque-sweep"``."""

    name: ClassVar[str] = "torque-sweep"
    sweep: ClassVar[bool] = True  # many runs, each headless: nothing single to watch live
    Params: ClassVar[type] = TorqueSweepParams

    def validate(self, scenario: Scenario[TorqueSweepParams]) -> None:
        for i, row in enumerate(scenario.params.rows):
            try:
                sc = row_scenario(scenario, row)
            except DezniroError as err:
                raise ScenarioError(f"{scenario.source}: key 'rows[{i}].set': {err}") from err
            if sc.params.throw is None:
                raise ScenarioError(f"{scenario.source}: key 'base': '{scenario.params.base}' has no [throw] "
                                    "to measure")

    def metric_names(self, scenario: Scenario[TorqueSweepParams]) -> set[str]:
        names = {"rows", "rows_agreeing_with_lab", "rows_disagreeing_with_lab"}
        for i in range(1, len(scenario.params.rows) + 1):
            names |= {f"row_{i}_{m}" for m in ROW_METRICS}
        return names

    def run(self, scenario: Scenario[TorqueSweepParams], ctx: RunContext) -> TaskResult:
        p = scenario.params
        rows = [row_scenario(scenario, row) for row in p.rows]
        backend = LocalBackend(min(p.jobs or ctx.jobs or available_cpus(), len(rows)))
        try:
            results = backend.map(_run_row, rows)
        finally:
            backend.close()
        if ctx.progress is not None:
            ctx.progress(1.0)
        metrics: Metrics = {"rows": len(rows)}
        table: list[dict[str, Any]] = []
        agree = disagree = 0
        for i, (row, sc, m) in enumerate(zip(p.rows, rows, results), start=1):
            wall = next(w for w in sc.params.walls if sc.params.throw and w.name == sc.params.throw.wall)
            verdict = mujoco_verdict(m, wall.rows * wall.brick_size_m[2], wall.brick_size_m[2])
            knocks = float(m.get("knocked_fraction") or 0.0) >= 0.5  # type: ignore[arg-type]
            agrees = None if row.lab_knocks_most is None else knocks == row.lab_knocks_most
            agree += agrees is True
            disagree += agrees is False
            for key in ROW_METRICS[:-1]:
                metrics[f"row_{i}_{key}"] = m.get(key)
            metrics[f"row_{i}_agrees_with_lab"] = agrees
            forces = " then ".join(f"({', '.join(f'{v:g}' for v in ph.force_n)})" for ph in sc.params.force.phases)
            table.append({"row": i, "label": row.label, "forces_N": forces, "verdict": verdict,
                          "lab_verdict": row.lab_verdict, "agrees": agrees, **{k: m.get(k) for k in ROW_METRICS[:-1]}})
        metrics["rows_agreeing_with_lab"] = agree
        metrics["rows_disagreeing_with_lab"] = disagree
        files = write_tables(ctx, table) if ctx.out_dir is not None else []
        best = max(table, key=lambda r: float(r["knocked_fraction"] or 0.0))
        summary = (f"{len(rows)} throws in physics; most knocked: {best['label']} "
                   f"({float(best['knocked_fraction'] or 0.0) * 100:.0f} % of the wall); "
                   f"{disagree} rows where MuJoCo disagrees with the lab: see force_sweep.md")
        return TaskResult(metrics=metrics, files=files, summary=summary,
                          sim_time_s=sum(sc.params.duration_s for sc in rows))


def write_tables(ctx: RunContext, table: list[dict[str, Any]]) -> list[str]:
    """``force_sweep.csv`` (every metric of every row) and ``force_sweep.md`` (the lab's table, measured)."""
    assert ctx.out_dir is not None
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(table[0]))
    writer.writeheader()
    writer.writerows(table)
    md = ["| row | F [N] | knocked | release speed [m/s] | first touch along / height [cm] | saturated ticks "
          "| arm–wall contacts | MuJoCo | lab | agree |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for r in table:
        agrees = "not stated" if r["agrees"] is None else ("yes" if r["agrees"] else "**no: MuJoCo disagrees**")
        md.append(f"| {r['label']} | {r['forces_N']} | {r['bricks_knocked']} ({cell(r['knocked_fraction'], 100, 0)} %) "
                  f"| {cell(r['release_speed_m_s'])} | {cell(r['first_touch_along_m'], 100, 1)} / "
                  f"{cell(r['first_touch_height_m'], 100, 1)} | {r['saturated_ticks']} | {r['arm_wall_contacts']} "
                  f"| {r['verdict']} | {r['lab_verdict'] or 'not recorded'} | {agrees} |")
    write_text_atomic(ctx.out_dir / "force_sweep.csv", buf.getvalue())
    write_text_atomic(ctx.out_dir / "force_sweep.md", "\n".join(md) + "\n")
    return ["force_sweep.csv", "force_sweep.md"]
