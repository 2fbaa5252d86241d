"""The model lab's tuning table: one joint step response per gain row, each run in physics.

Every row applies the same Kp/Ki/Kd to all three joints and steps the joint reference from ``home`` to
the IK solution of ``sweep.step_xyz_m`` (a step, not a smooth move, so the classic step measures apply).
Rows run in parallel on local workers (``dezniro.workers``). Outputs: ``gain_sweep.csv``, ``gain_sweep.md``
and one overlay plot per joint; the verdict of each row comes from its measurements (dezniro.metrics.step_response).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro import plots
from dezniro.control.pid import MAX_KD, MAX_KI, MAX_KP
from dezniro.errors import ScenarioError, SimulationDiverged, UnreachablePose
from dezniro.io import write_text_atomic
from dezniro.metrics.step_response import (
    ENERGY_GROWTH,
    STILL_MOVING_FRACTION,
    RowClass,
    StepResponse,
    energy_growth,
    loop_energy,
    measure,
    row_classes,
)
from dezniro.scenario import Scenario
from dezniro.scenes.asset import ModelConfig
from dezniro.tasks.arm import JOINTS, ArmTargetsParams, ArmTargetsTask, ControllerConfig, TargetsConfig, Vec3
from dezniro.tasks.base import HEADLESS, Arrays, Metrics, RunContext, Setup, SimulationParams, TaskResult, simulate
from dezniro.workers.backends import LocalBackend, available_cpus

Gain = float | Vec3  # one gain for every joint, or one per joint (q0, q1, q2)


@dataclass(frozen=True)
class GainRow:
    """One row of the tuning table: the gains (one number for every joint, or one per joint), and what the
    lab wrote of it in Gazebo: its words (``lab_verdict``) and the class they name (``lab_class``), which is
    judged against the classes MuJoCo's measurements show (``dezniro.metrics.step_response.row_classes``)."""

    kp: Gain = field(metadata={"min": 0.0, "max": MAX_KP, "unit": "N·m/rad"})
    ki: Gain = field(default=0.0, metadata={"min": 0.0, "max": MAX_KI, "unit": "N·m/(rad·s)"})
    kd: Gain = field(default=0.0, metadata={"min": 0.0, "max": MAX_KD, "unit": "N·m·s/rad"})
    lab_verdict: str = ""
    lab_class: RowClass | None = None

    def check(self) -> tuple[str, str] | None:
        """The lab's words and their class come together."""
        if bool(self.lab_verdict) != (self.lab_class is not None):
            return "lab_class", "expected lab_verdict and lab_class together (the lab's words and the class they name)"
        return None

    def per_joint(self, gain: Gain) -> Vec3:
        """A gain as one number per joint."""
        return gain if isinstance(gain, tuple) else (gain, gain, gain)


@dataclass(frozen=True)
class SweepConfig:
    """The step target, the rows, which row the video shows, how many worker processes (0: one per core), and
    the settling time beyond which a stable row is called slow (default 2 s: the lab's move time between
    targets, so a slower controller is still settling when the next move starts)."""

    step_xyz_m: Vec3 = field(metadata={"min": -10.0, "max": 10.0, "unit": "m"})
    rows: tuple[GainRow, ...] = field(metadata={"min_len": 1})
    ik_solution: Literal["nearest", "elbow-up", "elbow-down"] = "elbow-up"
    video_row: int = field(default=0, metadata={"min": 0, "max": 1000})  # 0: the last row
    jobs: int = field(default=0, metadata={"min": 0, "max": 64})
    slow_settling_s: float = field(default=2.0, metadata={"gt": 0.0, "max": 3600.0, "unit": "s"})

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
        duration_s=p.duration_s, control_dt_s=p.control_dt_s, physics=p.physics, video=p.video, model=p.model,
        controller=ControllerConfig(kp=row.per_joint(row.kp), ki=row.per_joint(row.ki), kd=row.per_joint(row.kd)),
        targets=TargetsConfig(
            xyz_m=(p.sweep.step_xyz_m,), move_s=0.0, hold_s=p.duration_s,
            settle_window_s=p.duration_s, ik_solution=p.sweep.ik_solution,
        ),
    )
    return scenario.with_params(params)


def _run_row(scenario: Scenario[ArmTargetsParams]) -> dict[str, NDArray[np.float64]]:
    """One row's log. A row whose simulation diverges is a result, not a crash of the sweep: its log up to
    the divergence, held at the last good state (so every row's arrays have one length), and ``diverged_s``."""
    setup = ArmTargetsTask().setup(scenario)
    n = round(scenario.params.duration_s / scenario.params.control_dt_s) + 1
    try:
        arrays = simulate(setup, scenario, HEADLESS)
        diverged_s = math.nan
    except SimulationDiverged:
        arrays = setup.logger.arrays()
        good = np.all(np.isfinite(arrays["qpos"]), axis=1) & np.all(np.isfinite(arrays["qvel"]), axis=1)
        last = int(np.flatnonzero(good)[-1]) if good.any() else 0
        diverged_s = float(arrays["time"][last])
        dt = scenario.params.control_dt_s
        padded: dict[str, NDArray[np.float64]] = {}
        for key, a in arrays.items():
            if a.ndim == 0 or len(a) != len(arrays["time"]):
                padded[key] = a
            elif key == "time":
                padded[key] = a[0] + dt * np.arange(n)
            else:
                padded[key] = np.concatenate([a[: last + 1], np.repeat(a[last : last + 1], n - last - 1, axis=0)])
        arrays = padded
    arrays["target/q_ref"] = setup.extra["q_ref"][: len(arrays["time"])]
    arrays["diverged_s"] = np.array(diverged_s)
    # The loop's energy V (kinetic + gravity + the PD's spring) against the step's: growth means instability.
    q_goal = arrays["target/q_ref"][-1]
    kp = scenario.params.controller.kp
    model = setup.episode.model
    limit = motor_limits(model)
    v = loop_energy(model, arrays["qpos"], arrays["qvel"], kp, q_goal, limit)
    v_goal = float(loop_energy(model, q_goal[None, :], np.zeros((1, len(q_goal))), kp, q_goal, limit)[0])
    arrays["energy_j"] = v
    pd = not any(scenario.params.controller.ki)
    arrays["energy_growth"] = np.array(energy_growth(v, v_goal) if pd else math.nan)  # V is a PD's measure
    return arrays


def motor_limits(model: mujoco.MjModel) -> list[float]:
    """Each joint's motor torque limit [N·m], in joint order (the arm has one motor a joint; inf unlimited)."""
    limit = [math.inf] * model.njnt
    for a in range(model.nu):
        if model.actuator_ctrllimited[a]:
            limit[int(model.actuator_trnid[a, 0])] = float(model.actuator_ctrlrange[a, 1]) * abs(
                model.actuator_gear[a, 0])
    return limit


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
    """``Kp/Ki/Kd`` as the lab's tables write it: one triple for every joint, or Kp/Kd per joint (with Ki
    where any is set)."""
    if not any(isinstance(g, tuple) for g in (row.kp, row.ki, row.kd)):
        return f"{row.kp:g}/{row.ki:g}/{row.kd:g}"
    kp, ki, kd = row.per_joint(row.kp), row.per_joint(row.ki), row.per_joint(row.kd)
    if any(ki):
        return ", ".join(f"{p:g}/{i:g}/{d:g}" for p, i, d in zip(kp, ki, kd))
    return ", ".join(f"{p:g}/{d:g}" for p, d in zip(kp, kd))


class GainSweepTask:
    """``task = "arm-gain-sweep"``."""

    name: ClassVar[str] = "arm-gain-sweep"
    sweep: ClassVar[bool] = True  # many runs, each headless: nothing single to watch live
    Params: ClassVar[type] = GainSweepParams

    def validate(self, scenario: Scenario[GainSweepParams]) -> None:
        p = scenario.params
        # A row is judged slow if it settles after slow_settling_s, and settled only if it stays in the band
        # over the window's last 10 %: the window must be long enough to see both.
        need = p.sweep.slow_settling_s / (1 - STILL_MOVING_FRACTION)
        if p.duration_s < need:
            raise ScenarioError(
                f"{scenario.source}: key 'duration_s': expected at least {need:.3g} s (a row must be seen to settle "
                f"by sweep.slow_settling_s = {p.sweep.slow_settling_s:g} s and then stay), got {p.duration_s:g}")
        try:
            ArmTargetsTask().validate(row_scenario(scenario, scenario.params.sweep.rows[0]))
        except UnreachablePose as err:  # the row's target is the sweep's step: name the sweep's own key
            raise UnreachablePose(str(err).replace("key 'targets.xyz_m[0]'", "key 'sweep.step_xyz_m'")) from None

    def metric_names(self, scenario: Scenario[GainSweepParams]) -> set[str]:
        rows = scenario.params.sweep.rows
        names = {"rows", "rows_settled", "rows_agreeing", "rows_disagreeing"}
        for i, row in enumerate(rows, start=1):
            names |= {f"row_{i}_unstable", f"row_{i}_diverged_s", f"row_{i}_energy_growth"}
            if row.lab_class is not None:
                names.add(f"row_{i}_agrees_with_lab")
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
        classes: list[tuple[RowClass, ...]] = []
        for arrays in runs:
            t, q, q_ref = arrays["time"], arrays["qpos"], arrays["target/q_ref"]
            responses.append([measure(t, q[:, j], float(q_ref[-1, j])) for j in range(len(JOINTS))])
            diverged = math.isfinite(float(arrays["diverged_s"]))
            grows = float(arrays["energy_growth"]) > ENERGY_GROWTH  # NaN (a PID row): not judged by energy
            classes.append(row_classes(responses[-1], sweep.slow_settling_s, diverged, grows))
        metrics: Metrics = {"rows": len(sweep.rows)}
        agreeing = disagreeing = 0
        for i, (row, arrays, found) in enumerate(zip(sweep.rows, runs, classes), start=1):
            diverged_s = float(arrays["diverged_s"])
            metrics[f"row_{i}_diverged_s"] = diverged_s if math.isfinite(diverged_s) else None
            metrics[f"row_{i}_unstable"] = "unstable" in found
            growth = float(arrays["energy_growth"])
            metrics[f"row_{i}_energy_growth"] = None if math.isnan(growth) else growth
            if row.lab_class is not None:
                agrees = row.lab_class in found
                metrics[f"row_{i}_agrees_with_lab"] = agrees
                agreeing += agrees
                disagreeing += not agrees
        metrics["rows_agreeing"] = agreeing
        metrics["rows_disagreeing"] = disagreeing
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
            files += write_tables(ctx.out_dir, sweep.rows, responses, classes)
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
            "gains": np.array([[r.per_joint(r.kp), r.per_joint(r.ki), r.per_joint(r.kd)] for r in sweep.rows]),
            "energy_j": np.stack([r["energy_j"] for r in runs]),
        }
        judged = agreeing + disagreeing
        lab = f"; MuJoCo agrees with the lab on {agreeing} of {judged}" if judged else ""
        summary = f"{len(sweep.rows)} rows measured, {settled_rows} settled on every joint{lab}: see gain_sweep.md"
        return TaskResult(metrics=metrics, arrays=arrays_out, spec=spec, files=files, summary=summary,
                          sim_time_s=p.duration_s * len(sweep.rows))


def _fmt(v: float | None, digits: int = 3) -> str:
    return "n/a" if v is None else f"{v:.{digits}g}"


def write_tables(
    out_dir: Path, rows: tuple[GainRow, ...], responses: list[list[StepResponse]],
    classes: list[tuple[RowClass, ...]],
) -> list[str]:
    """``gain_sweep.csv`` (one line per row and joint, with the row's classes) and ``gain_sweep.md``: the
    lab's table as MuJoCo measures it, one line per row with the lab's words beside MuJoCo's classes, then
    every joint's measures."""
    header = ["row", "gains", "joint", "step_rad", "overshoot_pct", "rise_time_s", "settling_time_s",
              "steady_state_error_rad", "itae_rad_s2", "settled", "joint_verdict", "mujoco_classes",
              "lab_verdict", "lab_class", "agrees_with_lab"]
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(header)
    summary = ["| row | Kp/Ki/Kd | the lab said | MuJoCo shows | agrees |", "|---|---|---|---|---|"]
    detail = [
        "| row | Kp/Ki/Kd | joint | overshoot [%] | rise [s] | 2 % settling [s] | steady-state error [rad] "
        "| ITAE [rad·s²] | joint verdict |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for i, (row, per_joint, found) in enumerate(zip(rows, responses, classes), start=1):
        label = row_label(i, row)
        agrees = "" if row.lab_class is None else ("yes" if row.lab_class in found else "**no**")
        said = f"{row.lab_verdict} ({row.lab_class})" if row.lab_class else "not recorded"
        summary.append(f"| {i} | {label} | {said} | {', '.join(found)} | {agrees or 'n/a'} |")
        for j, r in zip(JOINTS, per_joint):
            writer.writerow([i, label, j, r.step_rad, r.overshoot_pct, r.rise_time_s, r.settling_time_s,
                             r.steady_state_error_rad, r.itae_rad_s2, r.settled, r.verdict(), " ".join(
                                 c.replace(" ", "-") for c in found), row.lab_verdict, row.lab_class or "",
                             agrees.strip("*")])
            detail.append(
                f"| {i} | {label} | {j} | {_fmt(r.overshoot_pct)} | {_fmt(r.rise_time_s)} | "
                f"{_fmt(r.settling_time_s) if r.settled else 'not settled'} | {r.steady_state_error_rad:.3g} | "
                f"{r.itae_rad_s2:.3g} | {r.verdict()} |"
            )
    md = summary + ["", "Every joint's measures:", ""] + detail
    write_text_atomic(out_dir / "gain_sweep.csv", buf.getvalue())
    write_text_atomic(out_dir / "gain_sweep.md", "\n".join(md) + "\n")
    return ["gain_sweep.csv", "gain_sweep.md"]
