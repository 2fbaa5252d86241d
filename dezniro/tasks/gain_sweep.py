"""The model lab's tuning table: one joint step response per gain row, each run in physics.

Every row applies the same Kp/Ki/Kd to all three joints and steps the joint reference from ``home`` to
the IK solution of ``sweep.step_xyz_m`` (a step, not a smooth move, so the classic step measures apply).
Rows run in parallel on local workers (``dezniro.workers``). Outputs: ``gain_sweep.csv``, ``gain_sweep.md``
and one overlay plot per joint; the verdict of each row comes from its measurements (dezniro.metrics.step_response).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Literal

import numpy as np
from numpy.typing import NDArray

from dezniro import plots
from dezniro.io import write_text_atomic
from dezniro.metrics.step_response import StepResponse, measure
from dezniro.scenario import Scenario
from dezniro.scenes.asset import ModelConfig
from dezniro.tasks.arm import JOINTS, ArmTargetsParams, ArmTargetsTask, ControllerConfig, TargetsConfig, Vec3
from dezniro.tasks.base import HEADLESS, Arrays, Metrics, RunContext, Setup, SimulationParams, TaskResult, simulate
from dezniro.workers.backends import LocalBackend, available_cpus


@dataclass(frozen=True)
class GainRow:
    """One row of the tuning table; the same gains on every joint."""

    kp: float = field(metadata={"min": 0.0, "unit": "N·m/rad"})
    ki: float = field(default=0.0, metadata={"min": 0.0, "unit": "N·m/(rad·s)"})
    kd: float = field(default=0.0, metadata={"min": 0.0, "unit": "N·m·s/rad"})
    lab_verdict: str = ""  # what the lab wrote for this row in Gazebo, if known


@dataclass(frozen=True)
class SweepConfig:
    """The step target, the rows, which row the video shows, and how many worker processes (0: one per core)."""

    step_xyz_m: Vec3
    rows: tuple[GainRow, ...] = field(metadata={"min_len": 1})
    ik_solution: Literal["nearest", "elbow-up", "elbow-down"] = "elbow-up"
    video_row: int = field(default=0, metadata={"min": 0})  # 0: the last row
    jobs: int = field(default=0, metadata={"min": 0})

    def check(self) -> tuple[str, str] | None:
        """The video row must exist."""
        if self.video_row > len(self.rows):
            return "video_row", f"expected a row number 1..{len(self.rows)} (or 0 for the last), got {self.video_row}"
        return None


@dataclass(frozen=True, kw_only=True)
class GainSweepParams(SimulationParams):
    """The sweep task's keys: the arm model and the sweep."""

    model: ModelConfig
    sweep: SweepConfig


def row_scenario(scenario: Scenario[GainSweepParams], row: GainRow) -> Scenario[ArmTargetsParams]:
    """The arm scenario of one row: a step to the sweep target held for the whole duration."""
    p = scenario.params
    params = ArmTargetsParams(
        duration_s=p.duration_s, control_dt_s=p.control_dt_s, video=p.video, model=p.model,
        controller=ControllerConfig(kp=(row.kp,) * 3, ki=(row.ki,) * 3, kd=(row.kd,) * 3),
        targets=TargetsConfig(
            xyz_m=(p.sweep.step_xyz_m,), move_s=0.0, hold_s=p.duration_s,
            settle_window_s=p.duration_s, ik_solution=p.sweep.ik_solution,
        ),
    )
    return scenario.with_params(params)


def _run_row(scenario: Scenario[ArmTargetsParams]) -> dict[str, NDArray[np.float64]]:
    setup = ArmTargetsTask().setup(scenario)
    arrays = simulate(setup, scenario, HEADLESS)
    arrays["target/q_ref"] = setup.extra["q_ref"][: len(arrays["time"])]
    return arrays


def video_row(scenario: Scenario[GainSweepParams]) -> Scenario[ArmTargetsParams]:
    """The row the video shows (and the dm_env environment steps)."""
    sweep = scenario.params.sweep
    return row_scenario(scenario, sweep.rows[(sweep.video_row or len(sweep.rows)) - 1])


def simulate_rows(row_scenarios: list[Scenario[ArmTargetsParams]], jobs: int) -> list[dict[str, NDArray[np.float64]]]:
    """Simulate every row on ``jobs`` local workers (0: one per CPU this process may use); each row is
    independent and deterministic."""
    backend = LocalBackend(min(jobs or available_cpus(), len(row_scenarios)))
    try:
        return backend.map(_run_row, row_scenarios)
    finally:
        backend.close()


def row_label(i: int, row: GainRow) -> str:
    """``Kp/Ki/Kd`` as the lab's table writes it."""
    return f"{row.kp:g}/{row.ki:g}/{row.kd:g}"


class GainSweepTask:
    """``task = "arm-gain-sweep"``."""

    name: ClassVar[str] = "arm-gain-sweep"
    sweep: ClassVar[bool] = True  # many runs, each headless: nothing single to watch live
    Params: ClassVar[type] = GainSweepParams

    def validate(self, scenario: Scenario[GainSweepParams]) -> None:
        ArmTargetsTask().validate(row_scenario(scenario, scenario.params.sweep.rows[0]))

    def metric_names(self, scenario: Scenario[GainSweepParams]) -> set[str]:
        rows = scenario.params.sweep.rows
        names = {"rows", "rows_settled"}
        for i in range(1, len(rows) + 1):
            for j in JOINTS:
                for m in ("overshoot_pct", "rise_time_s", "settling_time_s", "steady_state_error_rad", "itae_rad_s2"):
                    names.add(f"row_{i}_{j}_{m}")
                names.add(f"row_{i}_{j}_settled")
        return names

    def setup(self, scenario: Scenario[GainSweepParams]) -> Setup:
        """One run of the sweep: its video row's (a sweep is many episodes; an environment steps one)."""
        return ArmTargetsTask().setup(video_row(scenario))

    def measure(self, scenario: Scenario[GainSweepParams], setup: Setup, arrays: Arrays) -> Metrics:
        """The video row's arm metrics (the sweep's own metrics need every row: see ``run``)."""
        return ArmTargetsTask().measure(video_row(scenario), setup, arrays)

    def run(self, scenario: Scenario[GainSweepParams], ctx: RunContext) -> TaskResult:
        p = scenario.params
        sweep: SweepConfig = p.sweep
        row_scenarios = [row_scenario(scenario, row) for row in sweep.rows]
        runs = simulate_rows(row_scenarios, sweep.jobs or ctx.jobs)
        if ctx.progress is not None:
            ctx.progress(1.0)
        responses: list[list[StepResponse]] = []
        for arrays in runs:
            t, q, q_ref = arrays["time"], arrays["qpos"], arrays["target/q_ref"]
            responses.append([measure(t, q[:, j], float(q_ref[-1, j])) for j in range(len(JOINTS))])
        metrics: Metrics = {"rows": len(sweep.rows)}
        settled_rows = 0
        for i, per_joint in enumerate(responses, start=1):
            for j, r in zip(JOINTS, per_joint):
                metrics[f"row_{i}_{j}_overshoot_pct"] = r.overshoot_pct
                metrics[f"row_{i}_{j}_rise_time_s"] = r.rise_time_s
                metrics[f"row_{i}_{j}_settling_time_s"] = r.settling_time_s
                metrics[f"row_{i}_{j}_steady_state_error_rad"] = r.steady_state_error_rad
                metrics[f"row_{i}_{j}_itae_rad_s2"] = r.itae_rad_s2
                metrics[f"row_{i}_{j}_settled"] = r.settled
            settled_rows += all(r.settled for r in per_joint)
        metrics["rows_settled"] = settled_rows
        files: list[str] = []
        spec = None
        if ctx.out_dir is not None:
            files += write_tables(ctx.out_dir, sweep.rows, responses)
            files += plots.plot_sweep(runs, [row_label(i, r) for i, r in enumerate(sweep.rows)], JOINTS, ctx.out_dir)
            shown = video_row(scenario)
            setup = ArmTargetsTask().setup(shown)
            if ctx.video:
                simulate(setup, shown, RunContext(out_dir=ctx.out_dir, video=True))
            spec = setup.spec
        arrays_out: dict[str, NDArray[np.float64]] = {
            "time": runs[0]["time"],
            "qpos": np.stack([r["qpos"] for r in runs]),
            "qvel": np.stack([r["qvel"] for r in runs]),
            "ctrl": np.stack([r["ctrl"] for r in runs]),
            "pos/ee": np.stack([r["pos/ee"] for r in runs]),
            "quat/ee": np.stack([r["quat/ee"] for r in runs]),
            "target/q_ref": runs[0]["target/q_ref"],
            "target/xyz": np.array(sweep.step_xyz_m),
            "gains": np.array([[r.kp, r.ki, r.kd] for r in sweep.rows]),
        }
        summary = f"{len(sweep.rows)} rows measured, {settled_rows} settled on every joint: see gain_sweep.md"
        return TaskResult(metrics=metrics, arrays=arrays_out, spec=spec, files=files, summary=summary,
                          sim_time_s=p.duration_s * len(sweep.rows))


def _fmt(v: float | None, digits: int = 3) -> str:
    return "n/a" if v is None else f"{v:.{digits}g}"


def write_tables(out_dir: Path, rows: tuple[GainRow, ...], responses: list[list[StepResponse]]) -> list[str]:
    """``gain_sweep.csv`` (one line per row and joint) and ``gain_sweep.md`` (the lab's table, measured)."""
    header = ["kp", "ki", "kd", "joint", "step_rad", "overshoot_pct", "rise_time_s", "settling_time_s",
              "steady_state_error_rad", "itae_rad_s2", "settled", "verdict", "lab_verdict"]
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(header)
    md = [
        "| Kp/Ki/Kd | joint | overshoot [%] | rise [s] | 2 % settling [s] | steady-state error [rad] | ITAE [rad·s²] "
        "| MuJoCo verdict | lab verdict |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for i, (row, per_joint) in enumerate(zip(rows, responses)):
        for j, r in zip(JOINTS, per_joint):
            writer.writerow([row.kp, row.ki, row.kd, j, r.step_rad, r.overshoot_pct, r.rise_time_s,
                             r.settling_time_s, r.steady_state_error_rad, r.itae_rad_s2, r.settled,
                             r.verdict(), row.lab_verdict])
            lab = row.lab_verdict or "not recorded"
            if row.lab_verdict and row.lab_verdict.split(",")[0] not in r.verdict():
                lab += " (MuJoCo disagrees)"
            md.append(
                f"| {row_label(i, row)} | {j} | {_fmt(r.overshoot_pct)} | {_fmt(r.rise_time_s)} | "
                f"{_fmt(r.settling_time_s) if r.settled else 'not settled'} | {r.steady_state_error_rad:.3g} | "
                f"{r.itae_rad_s2:.3g} | {r.verdict()} | {lab} |"
            )
    write_text_atomic(out_dir / "gain_sweep.csv", buf.getvalue())
    write_text_atomic(out_dir / "gain_sweep.md", "\n".join(md) + "\n")
    return ["gain_sweep.csv", "gain_sweep.md"]
