"""A sweep's aggregates: ``sweep.csv`` (a row per run), ``summary.json`` and ``summary.md`` (per grid point:
runs, success rate with its 95 % Wilson interval, median and 5th/95th percentiles of each metric), and the
plots of success rate and of one metric against each swept key."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dezniro.io import write_json_atomic, write_text_atomic

Row = dict[str, Any]
# statuses of runs that ended with a verdict (a crash counts as a failed run; an interrupted one not at all)
JUDGED = ("succeeded", "failed", "diverged", "crashed", "error")


def cell(value: Any) -> str:
    """A CSV cell: numbers as Python writes them, lists as JSON, None empty."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value)
    return str(value)


def label(value: Any) -> str:
    """A grid value as a short label."""
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(label(v) for v in value) + "]"
    return str(value)


def write_csv(path: Path, rows: Sequence[Row], keys: Sequence[str]) -> None:
    """``sweep.csv``: the run, its folder, each grid key, seed, status, exit code, wall time, every metric."""
    metric_names = sorted({m for r in rows for m in r.get("metrics", {})})
    columns = ["run", "folder", *keys, "seed", "status", "exit_code", "wall_s", *metric_names]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for r in sorted(rows, key=lambda r: r["run"]):
        values = dict(r["values"])
        writer.writerow([cell(r["run"]), r["folder"], *(cell(values.get(k)) for k in keys), cell(r["seed"]),
                         r["status"], cell(r["exit_code"]), cell(r["wall_s"]),
                         *(cell(r.get("metrics", {}).get(m)) for m in metric_names)])
    write_text_atomic(path, buf.getvalue())


def wilson(successes: int, n: int) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate (scipy's ``binomtest``)."""
    if n == 0:
        return (math.nan, math.nan)
    from scipy.stats import binomtest  # scipy.stats takes 0.5 s to import: the summary's, not every worker's

    ci = binomtest(successes, n).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


def point_summary(rows: Sequence[Row]) -> dict[str, Any]:
    """One grid point's runs: counts, success rate and interval, and each metric's spread."""
    judged = [r for r in rows if r["status"] in JUDGED]
    succeeded = sum(r["status"] == "succeeded" for r in judged)
    low, high = wilson(succeeded, len(judged))
    out: dict[str, Any] = {
        "runs": len(rows), "judged": len(judged), "succeeded": succeeded,
        "crashed": sum(r["status"] == "crashed" for r in rows),
        "success_rate": succeeded / len(judged) if judged else None,
        "success_rate_ci95": [low, high] if judged else None,
        "metrics": {},
    }
    names = sorted({m for r in judged for m in r.get("metrics", {})})
    for name in names:
        values = [r["metrics"].get(name) for r in judged]
        if all(isinstance(v, bool) for v in values if v is not None) and any(isinstance(v, bool) for v in values):
            flags = [v for v in values if v is not None]
            out["metrics"][name] = {"n": len(flags), "fraction_true": sum(flags) / len(flags)}
            continue
        numbers = np.array([v for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)
                            and math.isfinite(v)], dtype=float)
        if len(numbers):
            p5, median, p95 = np.percentile(numbers, [5, 50, 95])
            out["metrics"][name] = {"n": len(numbers), "median": float(median), "p5": float(p5), "p95": float(p95)}
    return out


def group(rows: Sequence[Row], keys: Sequence[str]) -> list[tuple[tuple[Any, ...], list[Row]]]:
    """Rows by their values of ``keys``, in the order the points first appear."""
    groups: dict[str, tuple[tuple[Any, ...], list[Row]]] = {}
    for r in sorted(rows, key=lambda r: r["run"]):
        values = dict(r["values"])
        point = tuple(values.get(k) for k in keys)
        groups.setdefault(json.dumps(point), (point, []))[1].append(r)
    return list(groups.values())


def summarise(rows: Sequence[Row], keys: Sequence[str]) -> list[dict[str, Any]]:
    """A summary per grid point (one for a seeds-only sweep)."""
    return [{"point": dict(zip(keys, point)), **point_summary(point_rows)} for point, point_rows in group(rows, keys)]


def _fmt(v: float | None, digits: int = 4) -> str:
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}g}"


def summary_markdown(summary: list[dict[str, Any]], keys: Sequence[str], metric: str | None, total: int) -> str:
    """``summary.md``: one line per grid point: success rate [95 % CI] and the chosen metric's spread."""
    head = [*keys, "runs", "succeeded", "success rate [95 % CI]"]
    if metric:
        head.append(f"{metric}: median [p5, p95]")
    lines = [f"{sum(s['runs'] for s in summary)} of {total} runs finished; success rate with its 95 % Wilson "
             "interval; crashed runs count as failed, interrupted ones not at all.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in summary:
        rate = s["success_rate"]
        ci = s["success_rate_ci95"]
        cells = [label(s["point"][k]) for k in keys]
        cells += [str(s["runs"]), str(s["succeeded"]),
                  "n/a" if rate is None else f"{100 * rate:.0f} % [{100 * ci[0]:.0f}, {100 * ci[1]:.0f}]"]
        if metric:
            m = s["metrics"].get(metric)
            if m is None:
                cells.append("n/a")
            elif "median" in m:
                cells.append(f"{_fmt(m['median'])} [{_fmt(m['p5'])}, {_fmt(m['p95'])}]")
            else:
                cells.append(f"{100 * m['fraction_true']:.0f} % true")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_summaries(out_dir: Path, rows: Sequence[Row], keys: Sequence[str], metric: str | None,
                    total: int) -> list[dict[str, Any]]:
    """``sweep.csv``, ``summary.json``, ``summary.md``, each written atomically."""
    write_csv(out_dir / "sweep.csv", rows, keys)
    summary = summarise(rows, keys)
    write_json_atomic(out_dir / "summary.json", {"keys": list(keys), "metric": metric, "total_runs": total,
                                                 "points": _finite(summary)})
    write_text_atomic(out_dir / "summary.md", summary_markdown(summary, keys, metric, total))
    return summary


def _finite(obj: Any) -> Any:
    """NaN to None, for strict JSON."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    return obj
