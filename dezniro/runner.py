"""Run a validated scenario into an output folder: metrics.json, trajectory.npz, scene.xml, video, plots."""

from __future__ import annotations

import contextlib
import errno
import fcntl
import functools
import importlib.metadata
import math
import os
import platform
import shutil
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import IO, Any, Literal

import imageio_ffmpeg
import mujoco
import numpy as np

from dezniro import interrupts
from dezniro.control.plugin import ControllerRaised, Origin, controllers_record
from dezniro.errors import (
    EXIT_BAD_INPUT,
    EXIT_RUN_FAILED,
    ControllerFailed,
    ModelError,
    OutputError,
    RunFault,
    ScenarioError,
    SimulationDiverged,
    UnreachablePose,
)
from dezniro.io import write_bytes_atomic, write_json_atomic, write_npz_atomic, write_text_atomic
from dezniro.metrics.record import MetricsRecord, Scalar
from dezniro.names import resolve
from dezniro.report import write_index, write_report
from dezniro.report.page import SCENARIO_COPY
from dezniro.scenario import Scenario
from dezniro.sim.episode import Observer
from dezniro.tasks import task_of
from dezniro.tasks.base import (
    HEADLESS,
    Arrays,
    Built,
    ComputedTask,
    Ended,
    Outcome,
    RowRun,
    RunContext,
    SimulatedTask,
    SweepTask,
    Task,
    build_run,
    rows_sim_time_s,
    run_baselines,
    run_row,
    simulate,
)
from dezniro.version import __version__
from dezniro.workers.backends import LocalBackend, available_cpus

Metrics = dict[str, Scalar]  # metrics.json: the header, the task's metrics by name, the verdict
# What a run writes: ``full`` everything (metrics.json, run.json, the scenario as run, trajectory.npz, scene.xml
# and .mjb, the task's plots and tables, report.html), ``lean`` only metrics.json and run.json (a campaign's
# runs: writing the rest is most of a short run's cost; ``replay`` and the report need ``full``).
Outputs = Literal["full", "lean"]
OUTPUTS: tuple[Outputs, ...] = ("full", "lean")

EXIT_SUCCESS = 0
EXIT_TASK_FAILED = EXIT_RUN_FAILED  # a run whose criteria do not hold, or that failed (dezniro.errors.RunFailure)
EXIT_INTERRUPTED = 130
__all__ = ["EXIT_BAD_INPUT", "EXIT_INTERRUPTED", "EXIT_SUCCESS", "EXIT_TASK_FAILED", "Report", "RunFault", "execute",
           "judge", "preflight", "prepare_out_dir"]


@dataclass(frozen=True)
class Prepared:
    """A simulating task's run, built once before anything is written (for the video's camera check, the run
    and an environment): the ``Built``, or the measurement of a run that ends before anything moves, or the
    pose out of reach that stops it."""

    built: Built[Any] | None = None
    ended: Ended[Any, Any] | None = None
    unreachable: UnreachablePose | None = None


@dataclass
class TaskResult:
    """What a task's run produced, for the runner to judge and write: its metrics by name, the trajectory
    (the log and the measurement's references), the model that ran, the task's files, the failure hint, the
    summary line and the simulated time [s]."""

    metrics: Metrics
    arrays: Arrays = field(default_factory=dict)
    spec: mujoco.MjSpec | None = None
    files: list[str] = field(default_factory=list)
    hint: str | None = None
    summary: str | None = None
    sim_time_s: float = 0.0
    record: MetricsRecord | None = None  # the task's typed metrics (None for an unreachable pose)
    contradiction: str | None = None  # what the run contradicts of the file's declarations (fails the run)


@dataclass(frozen=True)
class Report:
    """The outcome of a run: the metrics as written to metrics.json, the exit code and the wall time [s]."""

    metrics: Metrics
    exit_code: int
    wall_s: float
    out_dir: Path
    summary: str | None = None
    traceback: str | None = None  # a user's controller raised: the traceback of the user's frames
    result: TaskResult | None = None  # what the task produced (None when the run stopped before results)


LOCK_FILE = ".run.lock"
MAX_SUFFIX = 10_000


def default_out_dir(name: str, now: datetime | None = None) -> Path:
    """``runs/<name>-<YYYYmmdd-HHMMSS>`` under the current directory (``prepare_out_dir`` adds a suffix
    when another run took it)."""
    stamp = (now or datetime.now()).strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{name}-{stamp}"


@dataclass
class OutDir:
    """An output folder held by this run: created by it, or locked by it, so no other run writes there."""

    path: Path
    lock: IO[str] | None = None

    def release(self) -> None:
        """Let other runs have the folder (the lock file goes; the results stay)."""
        if self.lock is not None:
            (self.path / LOCK_FILE).unlink(missing_ok=True)
            self.lock.close()
            self.lock = None


def create_unique(base: Path) -> Path:
    """Create ``base``, or ``base-2``, ``base-3``, ... : the first that no one has. ``mkdir`` is atomic, so two
    runs started at the same moment never get the same folder."""
    try:
        base.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(f"cannot create output folder {base.parent}: {err}") from err
    for k in range(1, MAX_SUFFIX):
        path = base if k == 1 else base.with_name(f"{base.name}-{k}")
        try:
            path.mkdir()
        except FileExistsError:
            continue
        except OSError as err:
            raise OutputError(f"cannot create output folder {path}: {err}") from err
        return path
    raise OutputError(f"output folders {base}-2 to -{MAX_SUFFIX - 1} all exist; clean {base.parent} up")


RUN_MARKERS = ("run.json", "metrics.json", "sweep.json", "tune.json")  # what a folder of a run holds


def prepare_out_dir(out_dir: Path | None, force: bool, name: str = "run", clear: bool = False,
                    taken: str = "pass --force to overwrite it") -> OutDir:
    """The run's output folder.

    Without ``out_dir`` a fresh folder ``runs/<name>-<timestamp>[-k]`` is created exclusively. A given
    ``out_dir`` is created if missing and locked for the run (``flock``, released by the OS if the run dies);
    one that another run holds, or that has files in it (without ``force``), is an error, whose message ends
    with ``taken`` (what the caller's user can do about it). With ``force`` and ``clear`` (``--force``) the
    previous run's files are removed first, so none of another run's outputs stay beside the new ones; a
    folder with files but no run in it is never cleared.
    """
    if out_dir is None:
        return OutDir(create_unique(default_out_dir(name)))
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"output path {out_dir} exists and is not a folder")
    lock_path = out_dir / LOCK_FILE
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        ours = not lock_path.exists()  # a lock file made here goes again if the folder is refused
        lock = open(lock_path, "a")  # noqa: SIM115 - held for the run, closed by release()
    except OSError as err:
        raise OutputError(f"cannot create output folder {out_dir}: {err}") from err
    try:
        fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as err:
        lock.close()  # another run's lock: left as it is
        raise OutputError(f"output folder {out_dir} is in use by another run") from err

    def refuse(message: str) -> OutputError:
        if ours:
            lock_path.unlink(missing_ok=True)  # while still locked: no other run can have taken it meanwhile
        lock.close()
        return OutputError(message)

    others = [p for p in out_dir.iterdir() if p.name != LOCK_FILE]
    if others and not force:
        raise refuse(f"output folder {out_dir} already exists and is not empty; {taken}")
    if others and clear:
        if not any((out_dir / marker).is_file() for marker in RUN_MARKERS):
            raise refuse(f"output folder {out_dir} holds files that are not a run's (no "
                         f"{' or '.join(RUN_MARKERS)}); not clearing it: choose another --out")
        try:
            for path in others:
                shutil.rmtree(path) if path.is_dir() and not path.is_symlink() else path.unlink()
        except OSError as err:
            lock.close()
            raise OutputError(f"cannot clear the previous run from {out_dir}: {err}") from err
    lock.truncate(0)  # opened for appending, so as not to empty another run's before the flock said whose it is
    lock.write(f"{os.getpid()}\n")
    lock.flush()
    return OutDir(out_dir, lock)


def prepare(scenario: Scenario[Any], controllers: Mapping[str, Any] | None = None) -> Prepared | None:
    """Build a simulating task's run once, or a sweep's video row (None for a task without physics, or a sweep
    whose video shows no row), with the file's ``[controllers]`` and ``controllers`` (by group: instances or
    ``file.py:Class``, from the Python API) in place of the task's own."""
    task = task_of(scenario)
    if isinstance(task, SweepTask):
        row = task.video_row(scenario)
        if row is None:
            return None
        task, scenario = task.row_task, row
    if not isinstance(task, SimulatedTask):
        return None
    try:
        built = build_run(task, scenario, controllers)
    except UnreachablePose as err:
        return Prepared(unreachable=err)  # a result of the run (it reports the residuals), not bad input
    return Prepared(ended=built) if isinstance(built, Ended) else Prepared(built=built)


def preflight(scenario: Scenario[Any], video: bool,
              controllers: Mapping[str, Any] | None = None) -> Prepared | None:
    """What can be refused before anything runs or any folder is made: the run built once (its model, names
    and control period checked), and for a run with a video the encoder and the camera it looks through. The
    result is handed to ``execute``, which runs it without building again.

    Raises:
        InputError: one line naming the file and the key.
    """
    if video:
        check_encoder()
    prepared = prepare(scenario, controllers)
    if video and prepared is not None and prepared.built is not None:
        camera = scenario.params.video.camera  # a sweep's video row looks through the sweep's camera
        try:
            resolve(prepared.built.episode.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        except ModelError as err:
            raise ScenarioError(f"{scenario.source}: key 'video.camera': {err}") from None
    return prepared


def check_encoder() -> None:
    """The video encoder is there and runs, before anything does (``IMAGEIO_FFMPEG_EXE`` when set, else
    imageio-ffmpeg's own binary).

    Raises:
        OutputError: one line saying which encoder and what to do.
    """
    try:
        exe = imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError as err:
        raise OutputError(f"cannot record the video: {first_line(err)}; pass --no-video") from None
    try:  # ~20 ms; an encoder that does not start would otherwise fail only after the whole run
        ran = subprocess.run([exe, "-version"], capture_output=True, timeout=30, check=False)
        problem = None if ran.returncode == 0 else f"'{exe} -version' exits {ran.returncode}"
    except (OSError, subprocess.SubprocessError) as err:
        problem = f"{exe} does not run ({type(err).__name__}: {getattr(err, 'strerror', None) or err})"
    if problem is not None:
        source = "IMAGEIO_FFMPEG_EXE" if os.environ.get("IMAGEIO_FFMPEG_EXE") else "imageio-ffmpeg's ffmpeg"
        raise OutputError(f"cannot record the video: the encoder ({source}): {problem}; pass --no-video, or "
                          "point IMAGEIO_FFMPEG_EXE at ffmpeg")


def compiled_model_bytes(spec: mujoco.MjSpec) -> bytes:
    """The compiled model as MuJoCo's binary MJB: every number exact, unlike the XML writer's rounding."""
    model = spec.compile()
    buffer = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buffer)
    return buffer.tobytes()


def judge(scenario: Scenario, metrics: Metrics, contradiction: str | None = None) -> tuple[bool, str | None]:
    """Check the scenario's success criteria; the reason lists every failed one, after what the run
    contradicts of the file's declarations (which fails it whatever the criteria)."""
    if metrics.get("unreachable"):
        return False, "a step's pose is unreachable"
    failures = [f for c in scenario.common.success if (f := c.failure(metrics.get(c.metric))) is not None]
    if contradiction is not None:
        failures.insert(0, contradiction)
    return (not failures, "; ".join(failures) if failures else None)


def execute(
    scenario: Scenario,
    out_dir: Path,
    video: bool = True,
    progress: Callable[[float], None] | None = None,
    jobs: int = 0,
    live: Observer | None = None,
    index: bool = True,
    prepared: Prepared | None = None,
    outputs: Outputs = "full",
) -> Report:
    """Run ``scenario`` and write its outputs into ``out_dir`` (which must exist): metrics.json, run.json,
    the scenario file as run, the trajectory and model, then report.html, and the index of the folder of runs.

    A diverged simulation and Ctrl-C are recorded as failures (exit codes 1 and 130), with their report;
    nothing already written is left half-written. ``live`` watches the run as it happens (a viewer). A sweep
    passes ``index=False`` and writes its folder's index itself, once for many runs. ``prepared`` is the run
    ``preflight`` built (built here when not given). ``outputs="lean"`` writes metrics.json and run.json only
    (no video then).
    """
    if outputs not in OUTPUTS:
        raise ValueError(f"outputs: expected one of {OUTPUTS}, got {outputs!r}")
    lean = outputs == "lean"
    video = video and not lean
    task = task_of(scenario)
    header: dict[str, Any] = {"scenario": scenario.name, "seed": scenario.seed, "task": task.name}
    start = time.perf_counter()
    ctx = RunContext(out_dir=None if lean else out_dir, video=video, progress=progress, jobs=jobs, live=live)
    before = set(out_dir.iterdir())
    result: TaskResult | None = None
    user_traceback = None
    origins = prepared.built.origins if prepared is not None and prepared.built is not None else {}
    try:
        result = run_task(task, scenario, ctx, prepared)
    except SimulationDiverged as err:
        metrics: Metrics = {**header, "success": False, "reason": str(err), "diverged": True}
        exit_code = EXIT_TASK_FAILED
    except ControllerFailed as err:
        metrics = {**header, "success": False, "reason": str(err)}
        if isinstance(err, ControllerRaised):  # a user's controller raised: which group, when
            metrics.update(controller_failed=err.group, controller_failed_at_s=round(err.time_s, 9))
            user_traceback = err.traceback
        exit_code = EXIT_TASK_FAILED
    except KeyboardInterrupt:
        metrics = {**header, "success": False, "reason": INTERRUPTED, "interrupted": True}
        exit_code = EXIT_INTERRUPTED
    except OSError as err:  # a full disk, a folder gone, the video encoder killed: nothing of the run is kept
        why = write_failure(out_dir, err)  # before the partial files go, which frees the disk
        remove_new(out_dir, before)
        raise RunFault(f"the run stopped: cannot write into {out_dir}: {why}; nothing of the run was kept") from err
    except BaseException:  # a defect of ours: shown as one, and nothing of the run left behind
        remove_new(out_dir, before)
        raise
    wall_s = time.perf_counter() - start
    if result is not None:
        success, reason = judge(scenario, result.metrics, result.contradiction)
        if reason is not None and result.hint:
            reason = f"{reason} ({result.hint})"
        metrics = {**header, **result.metrics, "success": success}
        if reason is not None:
            metrics["reason"] = reason
        bad = sorted(k for k, v in metrics.items() if isinstance(v, float) and not math.isfinite(v))
        if bad:  # JSON has no NaN or infinity: such a metric is recorded as null, and the run fails saying which
            metrics.update(dict.fromkeys(bad))
            metrics["success"] = False
            metrics["reason"] = f"non-finite metrics (recorded as null): {', '.join(bad)}"
            metrics["non_finite_metrics"] = ", ".join(bad)
        exit_code = EXIT_SUCCESS if metrics["success"] else EXIT_TASK_FAILED
    # The results are written with Ctrl-C and SIGTERM held back, so they are complete whatever the moment;
    # one that came meanwhile is then recorded in metrics.json and the run exits 130.
    with interrupts.held() as pending:
        try:
            write_results(scenario, out_dir, metrics, result, wall_s, video, origins, lean)
        except OSError as err:
            why = write_failure(out_dir, err)
            remove_new(out_dir, before)
            raise RunFault(f"cannot write the run's results into {out_dir}: {why}; nothing of the run was "
                           "kept") from err
        if pending():
            metrics = {**metrics, "success": False, "interrupted": True,
                       "reason": f"{INTERRUPTED} while its results were written (they are complete)"}
            exit_code = EXIT_INTERRUPTED
            write_json_atomic(out_dir / "metrics.json", metrics)
            if not lean:
                write_report(out_dir)
    if index:
        try:
            write_index(out_dir.parent)
        except OSError:
            pass  # the folder of runs is not writable: the run's own results are complete, the index is a convenience
    return Report(metrics, exit_code, wall_s, out_dir, result.summary if result else None, user_traceback, result)


def run_task(task: Task[Any, Any], scenario: Scenario[Any], ctx: RunContext,
             prepared: Prepared | None = None) -> TaskResult:
    """The run in the runner's order: build (unless ``prepared``) → simulate → measure, then the task's files
    and summary. A pose out of reach found while building ends the run before anything moves."""
    params = scenario.params
    spec = None
    sim_time_s = 0.0
    if isinstance(task, SimulatedTask):
        prepared = prepared or prepare(scenario)
        assert prepared is not None
        if prepared.unreachable is not None:
            err = prepared.unreachable
            return TaskResult(metrics={"unreachable": True}, hint=str(err), summary=f"unreachable pose: {err}")
        if prepared.ended is not None:
            outcome: Outcome[Any, Any] = Outcome(prepared.ended.measured, {}, prepared.ended.state)
        else:
            built = prepared.built
            assert built is not None
            log = simulate(built, scenario, ctx)
            baselines = run_baselines(task, built)
            outcome = Outcome(task.measure(params, built.state, log, baselines), log, built.state)
            spec = built.spec
            sim_time_s = params.duration_s + rows_sim_time_s(baselines)
    elif isinstance(task, ComputedTask):
        state, measured = task.compute(scenario)
        outcome = Outcome(measured, {}, state)
    elif isinstance(task, SweepTask):
        rows = run_rows(task.row_task, task.rows(scenario), task.jobs(scenario) or ctx.jobs)
        if ctx.progress is not None:
            ctx.progress(1.0)
        table, measured = task.combine(scenario, rows)
        outcome = Outcome(measured, {}, table)
        sim_time_s = rows_sim_time_s(rows)
        shown = task.video_row(scenario)
        if shown is not None and ctx.out_dir is not None:
            built_row = prepared.built if prepared is not None and prepared.built is not None else (
                build_run(task.row_task, shown))
            if isinstance(built_row, Built):
                if ctx.video:
                    simulate(built_row, shown, RunContext(out_dir=ctx.out_dir, video=True))
                spec = built_row.spec
    else:
        raise TypeError(f"task {task.name!r} is not a SimulatedTask, ComputedTask or SweepTask")
    result = outcome.measured
    files = task.write_files(params, ctx.out_dir, outcome) if ctx.out_dir is not None else []
    return TaskResult(metrics=result.metrics.flat(), arrays={**outcome.log, **result.references}, spec=spec,
                      files=files, hint=result.hint, summary=task.summary(params, result.metrics),
                      sim_time_s=sim_time_s, record=result.metrics, contradiction=result.contradiction)


def run_rows(task: SimulatedTask[Any, Any, Any], rows: Sequence[Scenario[Any]], jobs: int) -> list[RowRun]:
    """Every row's run on ``jobs`` local workers (0: one per CPU this process may use); each row is independent
    and deterministic, so the order of the results is the rows' whatever the workers."""
    backend = LocalBackend(min(jobs or available_cpus(), len(rows)))
    try:
        return backend.map(functools.partial(run_row, task), rows)
    finally:
        backend.close()


def evaluate(scenario: Scenario[Any]) -> Metrics:
    """A scenario's metrics from a headless run that writes nothing (a tuner's objective)."""
    return dict(run_task(task_of(scenario), scenario, HEADLESS).metrics)


INTERRUPTED = "interrupted by the user (Ctrl-C or SIGTERM)"


def first_line(err: BaseException) -> str:
    """An exception's message as one line (an encoder's error carries its whole command line after it)."""
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


FULL_DISK_BYTES = 1 << 20  # less free space than this after a failed write: the disk is what is full


def write_failure(out_dir: Path, err: OSError) -> str:
    """Why a write failed, in words: a full disk says so even where the writer saw only its pipe break (the
    video encoder, whose own messages are kept off the terminal, dies of the full disk)."""
    try:
        free = shutil.disk_usage(out_dir).free
    except OSError:
        free = None
    if err.errno != errno.ENOSPC and free is not None and free < FULL_DISK_BYTES:
        return f"no space left on the device ({free // 1024} kB free; the writer saw: {first_line(err)})"
    return first_line(err)  # the system's own words, "No space left on device" among them


def remove_new(out_dir: Path, before: set[Path]) -> None:
    """Remove what this run added to its folder (its lock stays, for the caller to release)."""
    try:
        for path in set(out_dir.iterdir()) - before:
            if path.name != LOCK_FILE:
                shutil.rmtree(path, ignore_errors=True) if path.is_dir() else path.unlink(missing_ok=True)
    except OSError:
        pass  # the folder itself is gone


def record_interrupted(scenario: Scenario, out_dir: Path) -> None:
    """After Ctrl-C outside the task's run: a folder with no results gets a metrics.json that says so (one that
    has them keeps them: they are complete)."""
    if (out_dir / "metrics.json").is_file():
        return
    task = task_of(scenario)
    with interrupts.held(), contextlib.suppress(OSError):
        write_json_atomic(out_dir / "metrics.json", {"scenario": scenario.name, "seed": scenario.seed,
                                                     "task": task.name, "success": False, "interrupted": True,
                                                     "reason": INTERRUPTED})


def write_results(scenario: Scenario, out_dir: Path, metrics: Metrics, result: TaskResult | None, wall_s: float,
                  video: bool, origins: Mapping[str, Origin] | None = None, lean: bool = False) -> None:
    """metrics.json, the trajectory, the model, run.json with the scenario's copy, and the report (``lean``:
    metrics.json and run.json alone)."""
    write_json_atomic(out_dir / "metrics.json", metrics)
    if lean:
        write_run_record(scenario, out_dir, metrics, wall_s, result.sim_time_s if result else 0.0, video, origins,
                         outputs="lean")
        return
    if result is not None and result.arrays:
        write_npz_atomic(out_dir / "trajectory.npz", result.arrays)
    if result is not None and result.spec is not None:
        write_text_atomic(out_dir / "scene.xml", result.spec.to_xml())
        write_bytes_atomic(out_dir / "scene.mjb", compiled_model_bytes(result.spec))
    write_run_record(scenario, out_dir, metrics, wall_s, result.sim_time_s if result else 0.0, video, origins)
    write_report(out_dir)




def criteria_record(scenario: Scenario, metrics: Metrics) -> list[dict[str, Any]]:
    """Each success criterion as judged: its bounds, why, the measured value and whether it held."""
    return [{"metric": c.metric, "min": c.min, "max": c.max, "equals": c.equals, "why": c.why,
             "value": metrics.get(c.metric), "held": c.failure(metrics.get(c.metric)) is None}
            for c in scenario.common.success]


def versions() -> dict[str, str]:
    """The versions a run depends on, for its record."""
    return dict(_versions())


@functools.cache  # one process's versions do not change: a sweep's worker reads them once
def _versions() -> dict[str, str]:
    out = {"dezniro": __version__, "mujoco": mujoco.__version__, "numpy": np.__version__,
           "python": platform.python_version(), "platform": platform.platform()}
    for name in ("scipy", "dm_control", "mink", "imageio"):
        try:
            out[name] = importlib.metadata.version(name.replace("_", "-"))
        except importlib.metadata.PackageNotFoundError:
            pass
    return out


def write_run_record(
    scenario: Scenario, out_dir: Path, metrics: Metrics, wall_s: float, sim_s: float, video: bool,
    origins: Mapping[str, Origin] | None = None, outputs: Outputs = "full",
) -> None:
    """``run.json`` (how the run was made: file, overrides, the controllers of the user's that ran in place of
    the task's, criteria as judged, times, versions) and ``scenario.toml``, the file's text as it was when the
    run started (a ``full`` run's)."""
    text = None
    if outputs == "full":
        try:
            text = scenario.source.read_text(encoding="utf-8")
        except OSError:
            pass
    if text is not None:
        if scenario.overrides:
            text = "".join(f"# run with --set {o}\n" for o in scenario.overrides) + text
        write_text_atomic(out_dir / SCENARIO_COPY, text)
    write_json_atomic(
        out_dir / "run.json",
        {
            "scenario": scenario.name,
            "description": scenario.common.description,
            "scenario_file": str(scenario.source),
            "overrides": list(scenario.overrides),
            "controllers": controllers_record(scenario, origins or {}),
            "criteria": criteria_record(scenario, metrics),
            "wall_time_s": wall_s,
            "sim_time_s": sim_s,
            "finished_at": datetime.now().astimezone().isoformat(timespec="seconds"),
            "video": video,
            "outputs": outputs,
            "mujoco": mujoco.__version__,
            "python": platform.python_version(),
            "versions": versions(),
            "expected_success": scenario.common.expect.success,
        },
    )
