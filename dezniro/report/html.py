"""Small HTML helpers for the static pages: escaping, units from metric names, values, markdown tables, CSS.

Metric names carry their unit as a suffix (``brick_target_error_m``, ``peak_torque_s1_Nm``); this is the one
place that turns a suffix into a unit and a quantity a person reads.
"""

from __future__ import annotations

import html
import math
import re
from typing import Any

GENERATOR = "dezniro"  # <meta name="generator">: a page we wrote and may rewrite (never someone else's file)

# (suffix, unit shown, quantity): the longest suffix that matches wins.
_UNITS: tuple[tuple[str, str, str], ...] = (
    ("_rad_s2", "rad·s²", "Integrals of error"),
    ("_m_s", "m/s", "Speeds"),
    ("_Nm", "N·m", "Torques"),
    ("_N", "N", "Forces"),
    ("_mm", "mm", "Lengths"),
    ("_m", "m", "Lengths"),
    ("_s", "s", "Times"),
    ("_deg", "°", "Angles"),
    ("_rad", "rad", "Angles"),
    ("_pct", "%", "Percentages"),
    ("_fraction", "", "Fractions and ratios"),
    ("_ratio", "", "Fractions and ratios"),
    ("_reduction", "", "Fractions and ratios"),
)
_FAMILY = re.compile(r"^((?:row|set|target)_\d+)_(.+)$")


def esc(value: Any) -> str:
    """Text made safe for HTML, attributes included."""
    return html.escape(str(value), quote=True)


def unit_of(metric: str) -> tuple[str, str]:
    """(unit, quantity) of a metric from its name's suffix; counts and flags have no unit."""
    for suffix, unit, quantity in sorted(_UNITS, key=lambda u: -len(u[0])):
        if metric.endswith(suffix):
            return unit, quantity
    return "", "Counts, flags and outcomes"


def family_of(metric: str) -> tuple[str, str]:
    """A sweep's metrics come per row (``row_3_knocked_fraction``): the family ("row 3") and the rest."""
    match = _FAMILY.match(metric)
    if match is None:
        return "", metric
    return match.group(1).replace("_", " "), match.group(2)


def fmt_value(value: Any, unit: str = "") -> str:
    """A measured value as a person reads it: booleans as yes/no, floats to 4 significant digits, the unit."""
    if value is None:
        return "not measured"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        text = f"{value:.4g}"
    else:
        text = str(value)
    return f"{text} {unit}".strip() if unit not in ("", "°") else f"{text}{unit}"


def markdown_to_html(text: str) -> str:
    """The Markdown our tasks write (pipe tables, headings, **bold**, `code`, plain lines) as HTML; everything
    else escaped."""
    out: list[str] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        if line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].strip().startswith("|"):
                rows.append(lines[i].strip())
                i += 1
            out.append(_table(rows))
            continue
        if line.startswith("#"):
            level = min(6, len(line) - len(line.lstrip("#")) + 2)
            out.append(f"<h{level}>{_inline(line.lstrip('#').strip())}</h{level}>")
        elif line:
            out.append(f"<p>{_inline(line)}</p>")
        i += 1
    return "\n".join(out)


def _inline(text: str) -> str:
    out = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", esc(text))
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", out)


def _cells(row: str) -> list[str]:
    return [c.strip() for c in row.strip().strip("|").split("|")]


def _table(rows: list[str]) -> str:
    body = [r for r in rows if not re.fullmatch(r"\|?[\s:|-]+\|?", r)]
    if not body:
        return ""
    head, *rest = body
    parts = ["<table class='data'><thead><tr>"]
    parts += [f"<th>{_inline(c)}</th>" for c in _cells(head)]
    parts.append("</tr></thead><tbody>")
    for r in rest:
        parts.append("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in _cells(r)) + "</tr>")
    parts.append("</tbody></table>")
    return "".join(parts)


CSS = """
body { font: 15px/1.45 system-ui, -apple-system, "Segoe UI", sans-serif; margin: 0 auto; max-width: 1100px;
       padding: 1em 1.5em 3em; color: #1d2330; background: #fbfbfd; }
h1 { font-size: 1.6em; margin: 0.3em 0 0.1em; } h2 { font-size: 1.2em; margin-top: 1.8em;
     border-bottom: 1px solid #d8dbe3; padding-bottom: 0.2em; }
.description { color: #445; margin: 0.2em 0 1em; }
.verdict { font-size: 1.15em; font-weight: 600; padding: 0.6em 0.9em; border-radius: 6px; margin: 0.8em 0; }
.verdict.pass { background: #e3f5e6; color: #135c22; border: 1px solid #9fd3a8; }
.verdict.fail { background: #fde7e7; color: #8a1616; border: 1px solid #ef9f9f; }
.verdict.expected { background: #fff4dc; color: #6b4a00; border: 1px solid #e8c779; }
.reason { font-weight: 400; display: block; margin-top: 0.3em; }
table { border-collapse: collapse; margin: 0.5em 0; }
th, td { border: 1px solid #d8dbe3; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
th { background: #eef0f5; font-weight: 600; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
td.mark { white-space: nowrap; }
tr.held td.mark { color: #135c22; font-weight: 700; } tr.broken td.mark { color: #a11; font-weight: 700; }
tr.broken { background: #fff3f3; }
video, img.plot { max-width: 100%; border: 1px solid #d8dbe3; background: #fff; }
img.plot { display: block; margin: 0.6em 0; }
img.thumb { width: 160px; height: auto; border: 1px solid #d8dbe3; }
pre { background: #f1f2f6; border: 1px solid #d8dbe3; padding: 0.8em; overflow-x: auto; font-size: 13px; }
.groups { display: flex; flex-wrap: wrap; gap: 1.2em; } .groups section h3 { font-size: 1em; margin: 0.6em 0 0.2em; }
.muted { color: #667; }
"""


def page(title: str, body: str) -> str:
    """A whole self-contained page: inline CSS, no script, no network."""
    return (
        "<!doctype html>\n<html lang='en'><head><meta charset='utf-8'>"
        f"<meta name='generator' content='{GENERATOR}'>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>{esc(title)}</title><style>{CSS}</style></head>\n<body>\n{body}\n</body></html>\n"
    )
