"""``report.html``: one run folder as a page a person reads: what the scenario tried, whether each success
criterion held and why, the video beside the plots, the scenario file as run, versions and times.

Everything comes from the folder's own files (``metrics.json``, ``run.json``, ``scenario.toml``, the figures (SVG),
Markdown tables, ``video.mp4``), so a report can be written again for any run folder. The page is static:
inline CSS, no script, nothing from the network; the video and plots are the files beside it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from dezniro.io import write_text_atomic
from dezniro.report.html import esc, family_of, fmt_value, markdown_to_html, page, unit_of
from dezniro.report.index import plot_files, read_json, runs_in, runs_table, verdict_of
from dezniro.sim.video import POSTER

REPORT = "report.html"
SCENARIO_COPY = "scenario.toml"

# Keys of metrics.json that the page shows in its header, not among the metrics.
_HEADER_KEYS = {"scenario", "seed", "task", "success", "reason"}


def _bound(criterion: dict[str, Any]) -> str:
    unit = unit_of(str(criterion.get("metric", "")))[0]
    parts = []
    if criterion.get("equals") is not None:
        parts.append(f"= {fmt_value(bool(criterion['equals']))}")
    if criterion.get("min") is not None:
        parts.append(f"≥ {fmt_value(float(criterion['min']), unit)}")
    if criterion.get("max") is not None:
        parts.append(f"≤ {fmt_value(float(criterion['max']), unit)}")
    return ", ".join(parts)


def criteria_table(criteria: list[dict[str, Any]], metrics: dict[str, Any]) -> str:
    """One row per success criterion: metric, bound, measured value, held or not, the file's ``why``."""
    if not criteria:
        return "<p class='muted'>The scenario file states no success criteria.</p>"
    out = ["<table class='criteria'><thead><tr><th>metric</th><th>bound</th><th>measured</th><th>held</th>"
           "<th>why</th></tr></thead><tbody>"]
    for c in criteria:
        name = str(c.get("metric"))
        held = c.get("held")
        cls = "held" if held else "broken"
        mark = "✓ held" if held else "✗ not held"
        value = fmt_value(metrics.get(name), unit_of(name)[0])
        out.append(f"<tr class='{cls}'><td><code>{esc(name)}</code></td><td class='num'>{esc(_bound(c))}</td>"
                   f"<td class='num'>{esc(value)}</td><td class='mark'>{mark}</td>"
                   f"<td>{esc(c.get('why', ''))}</td></tr>")
    out.append("</tbody></table>")
    return "".join(out)


def metric_groups(metrics: dict[str, Any], shown: set[str]) -> str:
    """The metrics not already shown, grouped by quantity (and by row for a sweep), each with its unit."""
    groups: dict[tuple[str, str], list[tuple[str, str]]] = {}
    for name in sorted(metrics):
        if name in shown or name in _HEADER_KEYS:
            continue
        family, rest = family_of(name)
        unit, quantity = unit_of(rest)
        groups.setdefault((family, quantity), []).append((name, fmt_value(metrics[name], unit)))
    if not groups:
        return ""
    out = ["<div class='groups'>"]
    for (family, quantity), items in sorted(groups.items(), key=lambda g: (g[0][0] != "", g[0])):
        title = f"{family}: {quantity.lower()}" if family else quantity
        rows = "".join(f"<tr><td><code>{esc(n)}</code></td><td class='num'>{esc(v)}</td></tr>" for n, v in items)
        out.append(f"<section><h3>{esc(title)}</h3><table>{rows}</table></section>")
    out.append("</div>")
    return "".join(out)


def _versions(run: dict[str, Any]) -> str:
    versions = dict(run.get("versions") or {})
    for key in ("mujoco", "python"):
        if key in run and key not in versions:
            versions[key] = run[key]
    rows = [("wall time", f"{run['wall_time_s']:.2f} s" if "wall_time_s" in run else "not recorded"),
            ("simulated time", f"{run['sim_time_s']:.2f} s" if run.get("sim_time_s") else "no physics")]
    if run.get("wall_time_s") and run.get("sim_time_s"):
        rows.append(("real-time factor", f"{run['sim_time_s'] / run['wall_time_s']:.1f}x"))
    if run.get("finished_at"):
        rows.append(("finished at", str(run["finished_at"])))
    rows += [(name, str(v)) for name, v in sorted(versions.items())]
    return "<table>" + "".join(f"<tr><th>{esc(k)}</th><td>{esc(v)}</td></tr>" for k, v in rows) + "</table>"


def render(run_dir: Path) -> str:
    """The page of one run folder."""
    metrics = read_json(run_dir / "metrics.json")
    run = read_json(run_dir / "run.json")
    name = str(metrics.get("scenario") or run.get("scenario") or run_dir.name)
    verdict, cls = verdict_of(metrics, run)
    reason = metrics.get("reason")
    body = [f"<h1>{esc(name)}</h1>"]
    if run.get("description"):
        body.append(f"<p class='description'>{esc(run['description'])}</p>")
    reason_html = f"<span class='reason'>{esc(reason)}</span>" if reason else ""
    body.append(f"<div class='verdict {cls}' id='verdict'>{esc(verdict)}{reason_html}</div>")
    facts = [f"task <code>{esc(metrics.get('task', run.get('task', '?')))}</code>"]
    if metrics.get("seed") is not None:
        facts.append(f"seed {esc(metrics['seed'])}")
    if run.get("overrides"):
        facts.append("overrides " + ", ".join(f"<code>{esc(o)}</code>" for o in run["overrides"]))
    body.append(f"<p class='muted'>{' · '.join(facts)}</p>")

    criteria = list(run.get("criteria") or [])
    if metrics.get("task") not in ("sweep", "tune"):  # their runs have the criteria; they have their summaries
        body.append("<h2>Success criteria</h2>" + criteria_table(criteria, metrics))

    if (run_dir / "video.mp4").is_file():
        poster = f" poster='{POSTER}'" if (run_dir / POSTER).is_file() else ""
        body.append(f"<h2>Video</h2><video id='video' controls preload='metadata' src='video.mp4'{poster}></video>")
    plots = plot_files(run_dir)
    if plots:
        body.append("<h2>Plots</h2>" + "".join(
            f"<figure><img class='plot' src='{esc(p)}' alt='{esc(p)}'><figcaption class='muted'>{esc(p)}"
            "</figcaption></figure>" for p in plots))
    for table in sorted(run_dir.glob("*.md")):
        try:
            text = table.read_text(encoding="utf-8")
        except OSError:
            continue
        body.append(f"<h2>{esc(table.name)}</h2>" + markdown_to_html(text))
    children = runs_in(run_dir)
    if children:
        body.append(f"<h2>Runs ({len(children)})</h2>" + runs_table(children, run_dir))

    shown = {str(c.get("metric")) for c in criteria}
    groups = metric_groups(metrics, shown)
    if groups:
        body.append("<h2>Other metrics</h2>" + groups)
    try:
        scenario_text = (run_dir / SCENARIO_COPY).read_text(encoding="utf-8")
    except OSError:
        scenario_text = None
    if scenario_text is not None:
        where = f" (from {esc(run['scenario_file'])})" if run.get("scenario_file") else ""
        body.append(f"<h2>The scenario file as run{where}</h2><pre>{esc(scenario_text)}</pre>")
    body.append("<h2>Versions and times</h2>" + _versions(run))
    files = sorted(p.name for p in run_dir.iterdir() if p.is_file() and not p.name.startswith("."))
    body.append("<p class='muted'>Files: " + ", ".join(f"<a href='{esc(f)}'>{esc(f)}</a>" for f in files) + "</p>")
    return page(f"{name}: {verdict}", "\n".join(body))


def write_report(run_dir: Path) -> Path:
    """Write ``run_dir/report.html`` (atomically) and return its path."""
    path = run_dir / REPORT
    write_text_atomic(path, render(run_dir))
    return path
