"""Run a validated scenario into an output folder: metrics.json, trajectory.npz, scene.xml, video, plots."""

from __future__ import annotations

import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from dezniro.errors import OutputError, SimulationDiverged
from dezniro.io import write_bytes_atomic, write_json_atomic, write_npz_atomic, write_text_atomic
from dezniro.scenario import Scenario
from dezniro.tasks import TASKS
from dezniro.tasks.base import Metrics, RunContext

EXIT_SUCCESS = 0
EXIT_TASK_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


@dataclass(frozen=True)
class Report:
    """The outcome of a run: the metrics as written to metrics.json, the exit code and the wall time [s]."""

    metrics: Metrics
    exit_code: int
    wall_s: float
    out_dir: Path
    summary: str | None = None


def default_out_dir(name: str, now: datetime | None = None) -> Path:
    """``runs/<name>-<YYYYmmdd-HHMMSS>`` under the current directory."""
    stamp = (now or datetime.now()).strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{name}-{stamp}"


def prepare_out_dir(out_dir: Path, force: bool) -> Path:
    """Create the output folder; an existing non-empty one is an error unless ``force``."""
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"output path {out_dir} exists and is not a folder")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not force:
        raise OutputError(f"output folder {out_dir} already exists and is not empty; pass --force to overwrite it")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(f"cannot create output folder {out_dir}: {err}") from err
    return out_dir


def compiled_model_bytes(spec: mujoco.MjSpec) -> bytes:
    """The compiled model as MuJoCo's binary MJB: every number exact, unlike the XML writer's rounding."""
    model = spec.compile()
    buffer = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buffer)
    return buffer.tobytes()


def judge(scenario: Scenario, metrics: Metrics) -> tuple[bool, str | None]:
    """Check the scenario's success criteria; the reason lists every failed one."""
    if metrics.get("unreachable"):
        return False, "a step's pose is unreachable"
    failures = [f for c in scenario.common.success if (f := c.failure(metrics.get(c.metric))) is not None]
    return (not failures, "; ".join(failures) if failures else None)


def execute(
    scenario: Scenario,
    out_dir: Path,
    video: bool = True,
    progress: Callable[[float], None] | None = None,
    jobs: int = 0,
) -> Report:
    """Run ``scenario`` and write its outputs into ``out_dir`` (which must exist).

    A diverged simulation and Ctrl-C are recorded in metrics.json as failures (exit codes 1 and 130);
    nothing already written is left half-written.
    """
    task = TASKS[scenario.common.task]
    header: dict[str, Any] = {"scenario": scenario.name, "seed": scenario.common.seed, "task": task.name}
    start = time.perf_counter()
    ctx = RunContext(out_dir=out_dir, video=video, progress=progress, jobs=jobs)
    try:
        result = task.run(scenario, ctx)
    except SimulationDiverged as err:
        metrics: Metrics = {**header, "success": False, "reason": str(err), "diverged": True}
        write_json_atomic(out_dir / "metrics.json", metrics)
        return Report(metrics, EXIT_TASK_FAILED, time.perf_counter() - start, out_dir)
    except KeyboardInterrupt:
        metrics = {**header, "success": False, "reason": "interrupted by the user (Ctrl-C)", "interrupted": True}
        write_json_atomic(out_dir / "metrics.json", metrics)
        return Report(metrics, EXIT_INTERRUPTED, time.perf_counter() - start, out_dir)
    wall_s = time.perf_counter() - start
    success, reason = judge(scenario, result.metrics)
    if reason is not None and result.hint:
        reason = f"{reason} ({result.hint})"
    metrics = {**header, **result.metrics, "success": success}
    if reason is not None:
        metrics["reason"] = reason
    write_json_atomic(out_dir / "metrics.json", metrics)
    if result.arrays:
        write_npz_atomic(out_dir / "trajectory.npz", result.arrays)
    if result.spec is not None:
        write_text_atomic(out_dir / "scene.xml", result.spec.to_xml())
        write_bytes_atomic(out_dir / "scene.mjb", compiled_model_bytes(result.spec))
    sim_s = scenario.common.duration_s
    write_json_atomic(
        out_dir / "run.json",
        {
            "scenario_file": str(scenario.source),
            "wall_time_s": wall_s,
            "sim_time_s": sim_s,
            "video": video,
            "mujoco": mujoco.__version__,
            "python": platform.python_version(),
            "expected_success": scenario.common.expect.success,
        },
    )
    return Report(metrics, EXIT_SUCCESS if success else EXIT_TASK_FAILED, wall_s, out_dir, result.summary)
