"""``index.html``: every run in a folder of runs, newest first, one row each with a thumbnail.

A run folder is one that holds ``metrics.json``. The rows are read from the folders themselves, so an index
is always the folder's truth. Runs finishing together take turns (an ``flock`` on ``.index.lock``) to read
the folder and write the page, so the page written last was read last and lists every finished run.
"""

from __future__ import annotations

import fcntl
import json
import os
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

from dezniro.io import write_text_atomic
from dezniro.report.html import GENERATOR, esc, fmt_value, page, unit_of
from dezniro.sim.video import POSTER

INDEX = "index.html"
INDEX_LOCK = ".index.lock"


@dataclass(frozen=True)
class RunRow:
    """What the index shows of one run folder."""

    folder: Path
    scenario: str
    verdict: str
    success: bool
    key_metric: str
    wall_s: float | None
    finished: float  # POSIX time the run's metrics were written [s]
    thumb: str | None  # a file in the folder: the video's last frame, else the first plot
    page: str = "report.html"  # what the row links to: the report, or a lean run's metrics.json


def read_json(path: Path) -> dict[str, Any]:
    """A JSON object from a file, or {} when it is missing or unreadable (a run folder being written)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def verdict_of(metrics: dict[str, Any], run: dict[str, Any]) -> tuple[str, str]:
    """(text, css class) of a run's verdict, with the scenario file's expectation beside it."""
    success = bool(metrics.get("success"))
    if metrics.get("task") == "sweep":
        done = f"{metrics.get('succeeded', 0)} of {metrics.get('finished', 0)} finished runs succeeded"
        return (f"sweep complete: {done}", "pass") if success else (f"sweep incomplete: {done}", "fail")
    expected = run.get("expected_success", True)
    if success:
        if expected is False:
            return "succeeded, but the scenario file expected it to fail", "expected"
        return "succeeded", "pass"
    if expected is False:
        return "failed, as the scenario file expects", "expected"
    return "FAILED", "fail"


def key_metric(metrics: dict[str, Any], run: dict[str, Any]) -> str:
    """The first success criterion's measured value (the one the scenario names first), else ''."""
    for criterion in run.get("criteria", []):
        name = criterion.get("metric")
        if name in metrics:
            return f"{name} = {fmt_value(metrics[name], unit_of(name)[0])}"
    return ""


PLOT_SUFFIXES = (".svg", ".png")  # the runs' figures; PNG: those of runs written before the plots were SVG


def plot_files(folder: Path) -> list[str]:
    """The figures of a run folder by name (the video's poster is not one)."""
    return sorted(p.name for p in folder.iterdir() if p.suffix in PLOT_SUFFIXES and p.name != POSTER
                  and not p.name.startswith(".") and p.is_file()) if folder.is_dir() else []


def thumbnail(folder: Path) -> str | None:
    """The video's poster frame, else the first plot, else None."""
    if (folder / POSTER).is_file():
        return POSTER
    plots = plot_files(folder)
    return plots[0] if plots else None


def run_row(folder: Path) -> RunRow | None:
    """The index row of a run folder, or None if it holds no complete run."""
    metrics = read_json(folder / "metrics.json")
    if not metrics:
        return None
    run = read_json(folder / "run.json")
    text, _ = verdict_of(metrics, run)
    reason = metrics.get("reason")
    if reason and not metrics.get("success"):
        text = f"{text}: {reason}"
    wall = run.get("wall_time_s")
    return RunRow(
        folder=folder,
        scenario=str(metrics.get("scenario", folder.name)),
        verdict=text,
        success=bool(metrics.get("success")),
        key_metric=key_metric(metrics, run),
        wall_s=float(wall) if isinstance(wall, (int, float)) else None,
        finished=(folder / "metrics.json").stat().st_mtime,
        thumb=thumbnail(folder),
        page="report.html" if (folder / "report.html").is_file() else "metrics.json",
    )


def runs_in(root: Path) -> list[RunRow]:
    """Every run folder directly under ``root``, newest first."""
    rows = []
    try:
        children = [p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")]
    except OSError:
        return []
    for child in children:
        row = run_row(child)
        if row is not None:
            rows.append(row)
    return sorted(rows, key=lambda r: (-r.finished, r.folder.name))


def runs_table(rows: list[RunRow], base: Path) -> str:
    """The table of runs, with links and images relative to ``base`` (the page's folder)."""
    if not rows:
        return "<p class='muted'>No runs yet.</p>"
    out = ["<table class='runs'><thead><tr><th></th><th>scenario</th><th>verdict</th><th>key metric</th>"
           "<th>wall time</th><th>finished</th></tr></thead><tbody>"]
    for r in rows:
        rel = Path(os.path.relpath(r.folder, base)).as_posix()
        link = f"{rel}/{r.page}"
        thumb = f"<img class='thumb' src='{esc(rel)}/{esc(r.thumb)}' alt='{esc(r.scenario)}'>" if r.thumb else ""
        cls = "held" if r.success else "broken"
        wall = f"{r.wall_s:.1f} s" if r.wall_s is not None else ""
        when = datetime.fromtimestamp(r.finished).strftime("%Y-%m-%d %H:%M:%S")
        out.append(
            f"<tr class='{cls}'><td><a href='{esc(link)}'>{thumb}</a></td>"
            f"<td><a href='{esc(link)}'>{esc(r.scenario)}</a><br><span class='muted'>{esc(rel)}</span></td>"
            f"<td>{esc(r.verdict)}</td><td>{esc(r.key_metric)}</td><td class='num'>{wall}</td>"
            f"<td class='num'>{when}</td></tr>"
        )
    out.append("</tbody></table>")
    return "".join(out)


def ours(path: Path) -> bool:
    """True if ``path`` is missing or a page we generated (so rewriting it destroys nobody's file)."""
    try:
        head = path.read_text(encoding="utf-8", errors="replace")[:1000]
    except FileNotFoundError:
        return True
    except OSError:
        return False
    return f"name='generator' content='{GENERATOR}'" in head


def write_index(root: Path) -> Path | None:
    """Write ``root/index.html`` listing the runs under ``root``; None (nothing written) when an index.html
    there is not ours."""
    path = root / INDEX
    with open(root / INDEX_LOCK, "a") as lock:  # noqa: SIM115 - held while the folder is read and the page written
        fcntl.flock(lock.fileno(), fcntl.LOCK_EX)  # released when the file closes, or by the OS if the run dies
        if not ours(path):
            return None
        _write_index(root, path)
    return path


def _write_index(root: Path, path: Path) -> None:
    rows = runs_in(root)
    body = (f"<h1>Runs in {esc(root.resolve().name)}/</h1>"
            f"<p class='muted'>{len(rows)} run{'' if len(rows) == 1 else 's'}, newest first. Each links to its report."
            "</p>"
            + runs_table(rows, root))
    write_text_atomic(path, page(f"dezniro runs: {root.name}", body))
