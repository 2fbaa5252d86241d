"""The Python API, for notebooks and scripts: ``dezniro.load`` and ``dezniro.run``::

    >>> import dezniro
    >>> result = dezniro.run("arm-pid")                      # headless, nothing written
    >>> result.success, result.metrics.max_target_error_m    # the verdict and the typed metrics
    >>> result = dezniro.run("velocity-circle", controllers={"left_arm": MyTwist()}, out="runs/mine")

The same validation and errors as the command line, as exceptions instead of exit codes: an ``InputError``
(``dezniro.errors``) for bad input (exit 2 there), a ``RunFailure`` for a headless run that failed (exit 1: the
physics diverged, a controller raised or returned a bad command; a controller of yours that raised is a
``ControllerRaised`` whose ``traceback`` holds your frames and whose cause is your exception). With ``out``,
such a run is recorded in its folder, as the command line records it, and returned with ``success`` false.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dezniro import runner, tasks
from dezniro.control.plugin import as_override
from dezniro.metrics.record import MetricsRecord, Scalar
from dezniro.scenario import Scenario
from dezniro.tasks.base import HEADLESS


@dataclass(frozen=True)
class Result:
    """A run's outcome: whether it met its success criteria, its typed metrics (the task's ``Metrics``
    record; None when a pose was out of reach), why it failed, the folder it wrote (None when nothing was
    written), its trajectory (the logged arrays and the measurement's references, by name, as
    ``trajectory.npz`` holds them), ``metrics.json``'s flat values, and the task's one-line summary."""

    success: bool
    metrics: MetricsRecord | None
    reason: str | None
    folder: Path | None
    trajectory: dict[str, NDArray[Any]] = field(default_factory=dict)
    flat: dict[str, Scalar] = field(default_factory=dict)
    summary: str | None = None


def load(scenario: str | Path, overrides: Sequence[str] = ()) -> Scenario[Any]:
    """The validated scenario: a shipped name (``"arm-pid"``) or a path, with ``--set`` style overrides
    (``["controller.kp=[400,400,400]"]``).

    Raises:
        InputError: one line naming the file, the key and what was expected.
    """
    return tasks.load(str(scenario), list(overrides))


def run(scenario: str | Path | Scenario[Any], overrides: Sequence[str] = (),
        controllers: Mapping[str, Any] | None = None, out: str | Path | None = None, video: bool = False,
        seed: int | None = None) -> Result:
    """Run a scenario and judge it.

    Args:
        scenario: a shipped name, a path, or a scenario from ``load``.
        overrides: ``--set`` style changes (with a name or a path).
        controllers: by actuator group, your controller in place of the task's: an instance (a class with
            ``reset(model, data, task)`` and ``__call__(data)``, see ``dezniro.control.plugin``),
            ``"path/to/file.py:ClassName"`` (relative to the current folder) or ``"hold"``.
        out: a folder to write the run into, as ``run-scenario --out`` does (None: nothing is written).
        video: record ``video.mp4`` (only with ``out``).
        seed: another seed than the scenario's.

    Raises:
        InputError: bad input; nothing ran.
        RunFailure: without ``out``, the run failed (a divergence, a controller's fault). With ``out`` such a
            run is recorded in its folder, as the command line records it, and returned with ``success``
            false and the reason.
    """
    files = {g: c for g, c in (controllers or {}).items() if isinstance(c, str)}
    instances = {g: c for g, c in (controllers or {}).items() if not isinstance(c, str)}
    changes = [*overrides, *(as_override(g, text, Path.cwd(), f"controllers[{g!r}]") for g, text in files.items())]
    if seed is not None:
        changes.append(f"seed={seed}")
    if isinstance(scenario, Scenario):
        source: str = str(scenario.source)
        changes = [*scenario.overrides, *changes]
    else:
        source = str(scenario)
    sc = tasks.load(source, changes)
    if out is None:
        result = runner.run_task(tasks.task_of(sc), sc, HEADLESS, runner.prepare(sc, instances))
        success, reason = runner.judge(sc, result.metrics, result.contradiction)
        if reason is not None and result.hint:
            reason = f"{reason} ({result.hint})"
        return Result(success, result.record, reason, None, result.arrays, dict(result.metrics), result.summary)
    prepared = runner.preflight(sc, video, instances)
    folder = runner.prepare_out_dir(Path(out), force=False, name=sc.name, taken="give another out folder")
    try:
        report = runner.execute(sc, folder.path, video=video, prepared=prepared)
    finally:
        folder.release()
    m = report.metrics
    if m.get("interrupted"):
        raise KeyboardInterrupt  # the folder says so, as after run-scenario's Ctrl-C
    arrays = report.result.arrays if report.result is not None else {}
    record = report.result.record if report.result is not None else None
    reason = str(m["reason"]) if m.get("reason") is not None else None
    return Result(bool(m["success"]), record, reason, report.out_dir,
                  {k: np.asarray(v) for k, v in arrays.items()}, dict(m), report.summary)
