"""Running a sweep: every run through the same runner as ``run-scenario``, into its own folder
(``run-00000/`` ...), on a backend; the aggregates rewritten as runs finish and when the sweep ends.

Faults: a run that fails, diverges or crashes its worker is recorded as such and the sweep goes on. Ctrl-C
stops it: runs in flight are recorded as interrupted (a terminal's Ctrl-C reaches them too), nothing more is
started, and every finished run and the aggregates of what finished are kept. ``resume`` skips each run whose
folder holds a complete ``metrics.json`` (not interrupted) with the same content hash (``sweep-run.json``:
the base file's text and the run's overrides).
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dezniro import plots, runner, tasks
from dezniro.campaign.aggregate import JUDGED, Row, label, summarise, write_summaries
from dezniro.campaign.bundle import Bundle, outputs, pack, write_outputs
from dezniro.campaign.plan import Run, SweepPlan
from dezniro.io import write_json_atomic
from dezniro.report import write_index, write_report
from dezniro.workers.backends import Backend, Outcome

RUN_RECORD = "sweep-run.json"
UPDATE_EVERY_S = 2.0  # how often the aggregates are rewritten while runs finish [s]


@dataclass(frozen=True)
class Job:
    """What a worker needs to make one run (picklable): the base file, the overrides, the folder, the hash,
    and for a worker that shares no disk with the driver the inputs by content (``bundle``: then the run is
    made in a private folder and its files come back as data)."""

    base: str
    overrides: tuple[str, ...]
    folder: str
    run_hash: str
    video: bool = False
    bundle: Bundle | None = None
    outputs: runner.Outputs = "lean"


def run_one(job: Job) -> dict[str, Any]:
    """One run of a sweep, in a worker: load, execute into its folder, report its exit code and metrics (and,
    from a bundle, the run folder's files)."""
    if job.bundle is not None:
        with tempfile.TemporaryDirectory(prefix="dezniro-run-") as private:
            base = job.bundle.unpack(Path(private) / "in")
            folder = Path(private) / "out"
            value = _execute(Job(str(base), job.overrides, str(folder), job.run_hash, job.video, None, job.outputs))
            value["outputs"] = outputs(folder, skip=(runner.LOCK_FILE,))
            return value
    return _execute(job)


def _execute(job: Job) -> dict[str, Any]:
    folder = Path(job.folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_json_atomic(folder / RUN_RECORD, {"hash": job.run_hash, "overrides": list(job.overrides)})
    start = time.perf_counter()
    scenario = tasks.load(job.base, job.overrides)
    loaded = time.perf_counter()
    report = runner.execute(scenario, folder, video=job.video, index=False,  # records a Ctrl-C as interrupted
                            outputs=job.outputs)
    return {"exit_code": report.exit_code, "metrics": report.metrics, "wall_s": time.perf_counter() - start,
            "load_s": loaded - start, "worker": {"pid": os.getpid(), "rss_mb": resident_mb()}}


def resident_mb() -> float | None:
    """This process's resident memory [MB] (Linux's /proc; None elsewhere): a long campaign's workers are
    watched for growth."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return pages * os.sysconf("SC_PAGE_SIZE") / 1e6


def status_of(exit_code: int | None, metrics: dict[str, Any] | None, outcome: Outcome | None = None) -> str:
    """succeeded, failed, diverged, interrupted, crashed or error."""
    if outcome is not None and outcome.crashed:
        return "crashed"
    if outcome is not None and outcome.error is not None:
        return "error"
    metrics = metrics or {}
    if metrics.get("interrupted") or exit_code == runner.EXIT_INTERRUPTED:
        return "interrupted"
    if metrics.get("diverged"):
        return "diverged"
    return "succeeded" if metrics.get("success") else "failed"


def complete(folder: Path, run_hash: str) -> dict[str, Any] | None:
    """The metrics of a finished run in ``folder`` made from the same file and overrides, else None."""
    try:
        record = json.loads((folder / RUN_RECORD).read_text())
        metrics = json.loads((folder / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    if record.get("hash") != run_hash or metrics.get("interrupted") or "success" not in metrics:
        return None
    return dict(metrics)


def row(run: Run, status: str, exit_code: int | None, metrics: dict[str, Any] | None, wall_s: float | None,
        error: str | None = None, worker: dict[str, Any] | None = None) -> Row:
    out: Row = {"run": run.index, "folder": run.folder, "values": list(run.values), "seed": run.seed,
                "status": status, "exit_code": exit_code, "wall_s": wall_s,
                "metrics": {k: v for k, v in (metrics or {}).items() if k not in ("scenario", "task", "seed")}}
    if worker is not None:  # which process made it, and its memory after (summary.json; not a column)
        out["worker"] = worker
    if error:
        out["metrics"]["error"] = error
    return out


@dataclass
class SweepResult:
    """What a sweep did."""

    rows: list[Row]
    interrupted: bool
    resumed: int
    wall_s: float
    finished: list[int] = field(default_factory=list)  # run indices in the order they finished

    def count(self, status: str) -> int:
        return sum(r["status"] == status for r in self.rows)


def run_sweep(plan: SweepPlan, backend: Backend, out_dir: Path, resume: bool = False, video: bool = False,
              say: Any = None, outputs: runner.Outputs = "lean") -> SweepResult:
    """Run ``plan`` on ``backend`` into ``out_dir`` (which exists and is held by this sweep); each run writes
    ``outputs`` (``lean``: its metrics.json and run.json; ``full``, as a video needs: everything
    ``run-scenario`` writes)."""
    if video:
        outputs = "full"
    start = time.perf_counter()
    write_json_atomic(out_dir / "sweep.json", {
        "name": plan.name, "base": str(plan.base), "set": list(plan.common),
        "grid": {k: list(v) for k, v in plan.grid}, "seeds": [plan.seeds[0], plan.seeds[-1]] if plan.seeds else None,
        "metric": plan.metric, "runs": len(plan.runs), "backend": backend.name, "workers": backend.workers,
        "outputs": outputs})
    rows: dict[int, Row] = {}
    todo: list[Run] = []
    for r in plan.runs:
        done = complete(out_dir / r.folder, plan.run_hash(r)) if resume else None
        if done is not None:
            rows[r.index] = row(r, status_of(None, done), None, done, None)
        else:
            todo.append(r)
    resumed = len(rows)
    carried = not backend.shares_disk  # a cluster's workers get the inputs by content and hand the files back
    jobs = [Job(str(plan.base), r.overrides, str(out_dir / r.folder), plan.run_hash(r), video,
                pack(plan.base, r.overrides) if carried else None, outputs) for r in todo]
    interrupted = False
    finished: list[int] = []  # run indices in the order they finished (a worker's memory over the campaign)
    last_update = time.monotonic()
    try:
        for k, outcome in backend.outcomes(run_one, jobs):
            r = todo[k]
            if outcome.value is not None:
                v = outcome.value
                if "outputs" in v:  # the run's folder, made on a worker that shares no disk: written here
                    write_outputs(out_dir / r.folder, v.pop("outputs"))
                rows[r.index] = row(r, status_of(v["exit_code"], v["metrics"]), v["exit_code"], v["metrics"],
                                    v["wall_s"], worker=v.get("worker"))
                finished.append(r.index)
            else:
                rows[r.index] = row(r, status_of(None, None, outcome), None, None, None, outcome.error)
            if say is not None:
                say(f"run-sweep: {len(rows)}/{len(plan.runs)} {r.folder} {rows[r.index]['status']}")
            if time.monotonic() - last_update > UPDATE_EVERY_S:
                write_summaries(out_dir, list(rows.values()), plan.keys, plan.metric, len(plan.runs))
                write_index(out_dir)
                last_update = time.monotonic()
    except KeyboardInterrupt:
        interrupted = True
    for r in todo:  # runs stopped in flight wrote their own interrupted metrics.json
        if r.index not in rows:
            metrics = _read(out_dir / r.folder / "metrics.json")
            if metrics is not None:
                rows[r.index] = row(r, status_of(None, metrics), None, metrics, None)
    result = SweepResult(sorted(rows.values(), key=lambda r: r["run"]), interrupted, resumed,
                         time.perf_counter() - start, finished)
    finish(plan, out_dir, result, backend)
    return result


def _read(path: Path) -> dict[str, Any] | None:
    try:
        return dict(json.loads(path.read_text()))
    except (OSError, ValueError):
        return None


def finish(plan: SweepPlan, out_dir: Path, result: SweepResult, backend: Backend) -> None:
    """The aggregates, the plots, the sweep's own metrics.json and run.json, its report and its index."""
    rows = result.rows
    write_summaries(out_dir, rows, plan.keys, plan.metric, len(plan.runs))
    per_key = {}
    for key in plan.keys:
        per_key[key] = [{"label": label(s["point"][key]), **s} for s in summarise(rows, [key])]
    values = [r["metrics"].get(plan.metric) for r in rows if r["status"] in JUDGED] if plan.metric else []
    numbers = [float(v) for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)]
    plots.plot_campaign(per_key, plan.metric, numbers, out_dir)
    judged = [r for r in rows if r["status"] in JUDGED]
    crashed, errors = result.count("crashed"), result.count("error")
    metrics: dict[str, Any] = {
        "scenario": plan.name, "task": "sweep", "seed": None, "runs": len(plan.runs), "finished": len(judged),
        "succeeded": result.count("succeeded"), "failed": result.count("failed"),
        "diverged": result.count("diverged"), "crashed": crashed, "errors": errors,
        "interrupted_runs": result.count("interrupted"), "resumed": result.resumed,
        "success_rate": result.count("succeeded") / len(judged) if judged else None,
        "success": not result.interrupted and crashed == 0 and errors == 0 and len(judged) == len(plan.runs),
    }
    if result.interrupted:
        metrics["reason"] = (f"interrupted by the user (Ctrl-C) after {len(judged)} of {len(plan.runs)} runs; "
                             "run-sweep --resume goes on")
    elif crashed or errors:
        metrics["reason"] = f"{crashed} runs crashed their worker and {errors} raised an error: see sweep.csv"
    write_json_atomic(out_dir / "metrics.json", metrics)
    write_json_atomic(out_dir / "run.json", {
        "scenario": plan.name, "description": f"Sweep of {plan.base.stem}: {plan.description}",
        "scenario_file": str(plan.base), "overrides": list(plan.common), "criteria": [],
        "wall_time_s": result.wall_s, "sim_time_s": 0.0, "backend": backend.name, "workers": backend.workers,
        "versions": runner.versions(), "expected_success": True,
        "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
    write_index(out_dir)
    write_report(out_dir)
    write_index(out_dir.parent)
