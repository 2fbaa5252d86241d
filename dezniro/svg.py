"""Figures as SVG text: the runs' plots without a plotting library's start-up.

A run's figures are line plots over time, maps with paths on them and a heat map: the same few marks, drawn
once a run. matplotlib draws them well but costs a short run more than its physics (0.45 s to import, about
0.3 s a figure laying out its text; measured in README's benchmarks), so the runs write SVG themselves: the
browser lays out the text, and a figure costs milliseconds. Rasters (a map, a heat map) are embedded as PNG.

A ``Figure`` is a grid of ``Axes``; an axes collects marks in data coordinates and, when the figure is
written, derives its limits (the data's, 5 % padded, unless set), its ticks (1-2-2.5-5 steps, or decades on
a log axis) and the transform to pixels. Every mark is an element with its series' label in ``data-label``
and, for a plotted series, the data coordinates recoverable from the tick marks (``data-value`` on each
tick): what the tests read back.
"""

from __future__ import annotations

import math
import struct
import zlib
from base64 import b64encode
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal
from xml.sax.saxutils import escape, quoteattr

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dezniro.io import write_text_atomic

# matplotlib's "tab10" colours, the palette the lab's figures used
TAB10 = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
         "#17becf")
COLOURS = {"blue": TAB10[0], "orange": TAB10[1], "green": TAB10[2], "red": TAB10[3], "purple": TAB10[4],
           "brown": TAB10[5], "pink": TAB10[6], "grey": TAB10[7], "olive": TAB10[8], "cyan": TAB10[9],
           "black": "#000000", "gold": "#ffd700"}
# viridis at eight evenly spaced points, linear between them (a heat map's colour scale)
_VIRIDIS = np.array([[68, 1, 84], [70, 50, 127], [54, 92, 141], [39, 127, 142], [31, 161, 135],
                     [74, 194, 109], [159, 218, 58], [253, 231, 37]], dtype=np.float64)

Loc = Literal["upper right", "upper left", "lower left", "lower right"]
Marker = Literal["o", "s", "x", "*", "."]
FONT = 12  # px: tick labels; titles and axis labels a little larger
CHAR_PX = 0.6 * FONT  # a generous width of one character of the sans-serif font, for margins
ToPixels = Callable[[NDArray[np.float64]], NDArray[np.float64]]  # an axis's data -> pixel


def colour(name: str) -> str:
    """A named colour of the palette ("blue", "green", ...), or the CSS colour given."""
    return COLOURS.get(name, name)


def viridis(values: NDArray[np.float64]) -> NDArray[np.uint8]:
    """RGB (``values.shape + (3,)``) of values in [0, 1] on the viridis scale."""
    v = np.clip(np.nan_to_num(values), 0.0, 1.0) * (len(_VIRIDIS) - 1)
    i = np.minimum(v.astype(int), len(_VIRIDIS) - 2)
    f = (v - i)[..., None]
    return np.rint(_VIRIDIS[i] * (1 - f) + _VIRIDIS[i + 1] * f).astype(np.uint8)


def png(rgb: NDArray[np.uint8]) -> bytes:
    """A PNG file of an (h, w, 3) RGB or (h, w) grey image of bytes, top row first (the PNG standard: the
    signature, IHDR, one IDAT of the rows each behind filter byte 0, IEND; each chunk with its CRC-32)."""
    img = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w = img.shape[:2]
    kind = 2 if img.ndim == 3 else 0  # colour type: truecolour or greyscale
    rows = np.concatenate([np.zeros((h, 1), dtype=np.uint8), img.reshape(h, -1)], axis=1)

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    header = struct.pack(">IIBBBBB", w, h, 8, kind, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
            + chunk(b"IEND", b""))


def nice_ticks(lo: float, hi: float, target: int = 6) -> NDArray[np.float64]:
    """Round ticks (1, 2, 2.5 or 5 times a power of ten apart) inside [lo, hi], about ``target`` of them."""
    if not hi > lo:
        return np.array([lo])
    raw = (hi - lo) / target
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * mag >= raw * (1 - 1e-9))
    first, last = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
    return (np.arange(first, last + 1) * step).astype(np.float64)


def tick_label(value: float, step: float) -> str:
    """A tick's text with as many decimals as its step needs (no "-0")."""
    if step <= 0 or not math.isfinite(step):
        return f"{value:g}"
    decimals = max(0, -math.floor(math.log10(step) + 1e-9))
    if round(step / 10.0 ** -decimals, 6) % 1:  # 2.5, 0.25, ...
        decimals += 1
    text = f"{value:.{decimals}f}"
    return "0" if float(text) == 0 else text


def _limits(values: Sequence[NDArray[np.float64]], log: bool) -> tuple[float, float]:
    finite = [v[np.isfinite(v) & ((v > 0) if log else True)] for v in values]
    data = np.concatenate([f for f in finite if f.size] or [np.array([1.0 if log else 0.0])])
    lo, hi = float(data.min()), float(data.max())
    if log:
        lo, hi = math.log10(lo), math.log10(hi)
    if hi == lo:
        pad = max(abs(lo) * 0.05, 0.5)
        return lo - pad, hi + pad
    pad = 0.05 * (hi - lo)
    return lo - pad, hi + pad


def _decimate(x: NDArray[np.float64], y: NDArray[np.float64], columns: int) -> NDArray[np.intp]:
    """The indices that draw a line of increasing ``x`` exactly at ``columns`` pixel columns: each column's
    first, last, lowest and highest point (the M4 reduction), in order."""
    span = x[-1] - x[0]
    if len(x) <= 4 * columns or not span > 0:
        return np.arange(len(x))
    col = np.minimum(((x - x[0]) / span * columns).astype(np.intp), columns - 1)
    starts = np.flatnonzero(np.r_[True, col[1:] != col[:-1]])
    ends = np.r_[starts[1:], len(x)]
    keep = [starts, ends - 1]
    safe = np.where(np.isfinite(y), y, 0.0)
    for reduce in (np.minimum, np.maximum):
        best = reduce.reduceat(safe, starts)
        # the first index of each column holding its extreme
        hit = np.flatnonzero(safe == np.repeat(best, ends - starts))
        owner = np.searchsorted(starts, hit, side="right") - 1
        first = np.full(len(starts), -1)
        first[owner[::-1]] = hit[::-1]
        keep.append(first)
    return np.unique(np.concatenate(keep))


@dataclass
class _Mark:
    kind: str
    xs: NDArray[np.float64]
    ys: NDArray[np.float64]
    colour: str = TAB10[0]
    width: float = 1.5
    dash: str | None = None
    marker: Marker | None = None
    size: float = 4.0
    opacity: float = 1.0
    label: str | None = None
    fill: str | None = None
    image: NDArray[np.uint8] | None = None
    extra: NDArray[np.float64] | None = None  # segments' ends, arrows' directions, bands' tops


@dataclass
class Axes:
    """One panel: marks in data coordinates, its labels and how its axes are scaled."""

    box: tuple[float, float, float, float]  # x, y, width, height [px] of the plotting area
    title: str = ""
    xlabel: str = ""
    ylabel: str = ""
    xlim: tuple[float, float] | None = None
    ylim: tuple[float, float] | None = None
    log_y: bool = False
    equal: bool = False
    grid: bool = True
    xticks: tuple[Sequence[float], Sequence[str]] | None = None  # positions and labels (categories)
    yticks: Literal["left", "right", "none"] = "left"  # where the y axis's ticks and label go
    marks: list[_Mark] = field(default_factory=list)
    legend_at: Loc | None = None

    # marks ------------------------------------------------------------------------------------------------
    def line(self, x: ArrayLike, y: ArrayLike, colour_: str = "blue", width: float = 1.5, dash: str | None = None,
             marker: Marker | None = None, size: float = 4.0, label: str | None = None, opacity: float = 1.0) -> None:
        """A polyline through the points (broken where a value is not finite), with markers if asked."""
        self.marks.append(_Mark("line", _f(x), _f(y), colour(colour_), width, dash, marker, size, opacity, label))

    def points(self, x: ArrayLike, y: ArrayLike, marker: Marker = "o", colour_: str = "blue", size: float = 4.0,
               label: str | None = None, opacity: float = 1.0, edge: str | None = None) -> None:
        """Markers at the points."""
        self.marks.append(_Mark("points", _f(x), _f(y), colour(colour_), 1.0, None, marker, size, opacity, label,
                                fill=None if edge is None else colour(edge)))

    def segments(self, starts: ArrayLike, ends: ArrayLike, colour_: str = "blue", width: float = 0.5,
                 opacity: float = 1.0, label: str | None = None) -> None:
        """Independent segments from ``starts`` (n, 2) to ``ends`` (n, 2) (a roadmap's edges, a tree)."""
        a, b = _f(starts).reshape(-1, 2), _f(ends).reshape(-1, 2)
        self.marks.append(_Mark("segments", a[:, 0], a[:, 1], colour(colour_), width, None, None, 0, opacity,
                                label, extra=b))

    def arrows(self, at: ArrayLike, direction: ArrayLike, length_px: float = 10.0, colour_: str = "grey") -> None:
        """Arrows of one screen length from the points ``at`` (n, 2) along ``direction`` (n, 2)."""
        a = _f(at).reshape(-1, 2)
        self.marks.append(_Mark("arrows", a[:, 0], a[:, 1], colour(colour_), 0.8, None, None, length_px,
                                extra=_f(direction).reshape(-1, 2)))

    def band(self, x: ArrayLike, lo: ArrayLike, hi: ArrayLike, colour_: str = "blue", opacity: float = 0.25,
             label: str | None = None) -> None:
        """The area between ``lo`` and ``hi`` over ``x`` (broken where a value is not finite)."""
        self.marks.append(_Mark("band", _f(x), _f(lo), colour(colour_), 0, None, None, 0, opacity, label,
                                extra=_f(hi)))

    def errorbars(self, x: ArrayLike, y: ArrayLike, lo: ArrayLike, hi: ArrayLike, colour_: str = "blue",
                  label: str | None = None) -> None:
        """Points joined by a line, each with a capped bar from ``lo`` to ``hi``."""
        self.marks.append(_Mark("errorbars", _f(x), _f(y), colour(colour_), 1.5, None, "o", 4, 1.0, label,
                                extra=np.stack([_f(lo), _f(hi)], axis=1)))

    def bars(self, edges: ArrayLike, heights: ArrayLike, colour_: str = "blue", label: str | None = None) -> None:
        """A histogram: bar i spans ``edges[i]``..``edges[i+1]`` up from 0 to ``heights[i]``."""
        e, hgt = _f(edges), _f(heights)
        self.marks.append(_Mark("bars", e, np.r_[0.0, hgt], colour(colour_), 0.5, None, None, 0, 0.8, label))

    def hline(self, y: float, colour_: str = "black", width: float = 0.6) -> None:
        """A horizontal line across the panel."""
        self.marks.append(_Mark("hline", np.array([]), np.array([float(y)]), colour(colour_), width))

    def image(self, rgb: NDArray[np.uint8], extent: tuple[float, float, float, float]) -> None:
        """A raster of (h, w[, 3]) bytes over ``extent`` = (x0, x1, y0, y1), row 0 at y0 (a map's rows), each
        pixel one square, unsmoothed."""
        x0, x1, y0, y1 = extent
        self.marks.append(_Mark("image", np.array([x0, x1]), np.array([y0, y1]), image=np.asarray(rgb)))

    def legend(self, loc: Loc = "upper right") -> None:
        """A box of the labelled marks' swatches."""
        self.legend_at = loc

    # layout -----------------------------------------------------------------------------------------------
    def limits(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The x and y ranges drawn (log10 of y's on a log axis)."""
        xs: list[NDArray[np.float64]] = []
        ys: list[NDArray[np.float64]] = []
        for m in self.marks:
            if m.kind == "hline":
                ys.append(m.ys)
                continue
            xs.append(m.xs)
            ys.append(m.ys)
            if m.kind == "segments" and m.extra is not None:
                xs.append(m.extra[:, 0])
                ys.append(m.extra[:, 1])
            elif m.kind in ("band", "errorbars") and m.extra is not None:
                ys.append(m.extra.ravel())
        xlim = self.xlim or _limits(xs, False)
        if self.ylim is not None:
            ylim = (math.log10(self.ylim[0]), math.log10(self.ylim[1])) if self.log_y else self.ylim
        else:
            ylim = _limits(ys, self.log_y)
        if any(m.kind == "image" for m in self.marks) and self.xlim is None and self.ylim is None:
            img = next(m for m in self.marks if m.kind == "image")
            xlim, ylim = (float(img.xs[0]), float(img.xs[1])), (float(img.ys[0]), float(img.ys[1]))
        return xlim, ylim

    def frame(self) -> tuple[float, float, float, float]:
        """The plotting area in pixels, narrowed to keep one metre a metre on both axes if ``equal``."""
        x, y, w, h = self.box
        if not self.equal:
            return self.box
        (x0, x1), (y0, y1) = self.limits()
        scale = min(w / (x1 - x0), h / (y1 - y0))
        fw, fh = scale * (x1 - x0), scale * (y1 - y0)
        return x + (w - fw) / 2, y + (h - fh) / 2, fw, fh

    def svg(self, clip_id: str) -> str:
        (x0, x1), (y0, y1) = self.limits()
        fx, fy, fw, fh = self.frame()

        def px(v: NDArray[np.float64]) -> NDArray[np.float64]:
            return fx + (v - x0) / (x1 - x0) * fw

        def py(v: NDArray[np.float64]) -> NDArray[np.float64]:
            w = np.log10(np.where(v > 0, v, np.nan)) if self.log_y else v
            return fy + fh - (w - y0) / (y1 - y0) * fh

        out = [f"<g class='axes'><clipPath id='{clip_id}'><rect x='{fx:.1f}' y='{fy:.1f}' width='{fw:.1f}' "
               f"height='{fh:.1f}'/></clipPath>",
               f"<rect x='{fx:.1f}' y='{fy:.1f}' width='{fw:.1f}' height='{fh:.1f}' fill='white'/>"]
        out += self._ticks(px, py, (x0, x1), (y0, y1), (fx, fy, fw, fh))
        out.append(f"<g clip-path='url(#{clip_id})'>")
        for m in self.marks:
            out.append(_draw(m, px, py, (fx, fy, fw, fh)))
        out.append("</g>")
        out.append(f"<rect x='{fx:.1f}' y='{fy:.1f}' width='{fw:.1f}' height='{fh:.1f}' fill='none' "
                   "stroke='#333' stroke-width='0.8'/>")
        if self.title:
            out.append(_text(fx + fw / 2, fy - 8, self.title, size=FONT + 1, anchor="middle", cls="title"))
        if self.xlabel:
            out.append(_text(fx + fw / 2, fy + fh + 2.9 * FONT, self.xlabel, anchor="middle", cls="xlabel"))
        if self.ylabel:
            lx = fx + fw + 5.5 * CHAR_PX + FONT * 1.2 if self.yticks == "right" else fx - 5.5 * CHAR_PX - FONT * 1.2
            out.append(f"<text class='ylabel' transform='translate({lx:.1f},{fy + fh / 2:.1f}) rotate(-90)' "
                       f"text-anchor='middle' font-size='{FONT}'>{escape(self.ylabel)}</text>")
        if self.legend_at is not None:
            out.append(self._legend((fx, fy, fw, fh)))
        out.append("</g>")
        return "".join(out)

    def _ticks(self, px: ToPixels, py: ToPixels, xr: tuple[float, float], yr: tuple[float, float],
               frame: tuple[float, float, float, float]) -> list[str]:
        fx, fy, fw, fh = frame
        out = []
        if self.xticks is not None:
            xt = np.asarray(self.xticks[0], dtype=np.float64)
            xl = list(self.xticks[1])
        else:
            xt = nice_ticks(xr[0], xr[1], target=max(3, min(8, int(fw // 70))))
            step = float(xt[1] - xt[0]) if len(xt) > 1 else 0.0
            xl = [tick_label(v, step) for v in xt]
        for v, text in zip(xt, xl):
            x = float(px(np.array([v]))[0])
            if self.grid:
                out.append(f"<line class='grid' x1='{x:.1f}' y1='{fy:.1f}' x2='{x:.1f}' y2='{fy + fh:.1f}'/>")
            out.append(f"<line class='xtick' data-value='{v:.12g}' x1='{x:.1f}' y1='{fy + fh:.1f}' x2='{x:.1f}' "
                       f"y2='{fy + fh + 4:.1f}' stroke='#333'/>")
            out.append(_text(x, fy + fh + 4 + FONT, text, anchor="middle"))
        if self.yticks == "none":
            return out
        if self.log_y:
            decades = np.arange(math.ceil(yr[0] - 1e-9), math.floor(yr[1] + 1e-9) + 1)
            yt, yl = 10.0 ** decades, [f"1e{int(d)}" for d in decades]
        else:
            yt = nice_ticks(yr[0], yr[1], target=max(3, min(8, int(fh // 40))))
            step = float(yt[1] - yt[0]) if len(yt) > 1 else 0.0
            yl = [tick_label(v, step) for v in yt]
        for v, text in zip(yt, yl):
            y = float(py(np.array([v]))[0])
            if self.grid:
                out.append(f"<line class='grid' x1='{fx:.1f}' y1='{y:.1f}' x2='{fx + fw:.1f}' y2='{y:.1f}'/>")
            edge, out_px = (fx + fw, 4.0) if self.yticks == "right" else (fx, -4.0)
            out.append(f"<line class='ytick' data-value='{v:.12g}' x1='{edge + out_px:.1f}' y1='{y:.1f}' "
                       f"x2='{edge:.1f}' y2='{y:.1f}' stroke='#333'/>")
            out.append(_text(edge + 1.5 * out_px, y + FONT * 0.35, text, anchor="start" if out_px > 0 else "end"))
        return out

    def _legend(self, frame: tuple[float, float, float, float]) -> str:
        fx, fy, fw, fh = frame
        items = [m for m in self.marks if m.label]
        if not items:
            return ""
        width = 34 + CHAR_PX * max(len(m.label or "") for m in items)
        height = 6 + 16 * len(items)
        right, bottom = "right" in (self.legend_at or ""), "lower" in (self.legend_at or "")
        lx = fx + fw - width - 6 if right else fx + 6
        ly = fy + fh - height - 6 if bottom else fy + 6
        out = [f"<g class='legend'><rect x='{lx:.1f}' y='{ly:.1f}' width='{width:.1f}' height='{height:.1f}' "
               "fill='white' fill-opacity='0.85' stroke='#bbb'/>"]
        for i, m in enumerate(items):
            y = ly + 12 + 16 * i
            if m.kind in ("line", "errorbars", "segments", "hline"):
                dash = f" stroke-dasharray='{m.dash}'" if m.dash else ""
                out.append(f"<line x1='{lx + 6:.1f}' y1='{y - 4:.1f}' x2='{lx + 26:.1f}' y2='{y - 4:.1f}' "
                           f"stroke='{m.colour}' stroke-width='{max(m.width, 1.2):.1f}'{dash}/>")
            if m.kind in ("band", "bars"):
                out.append(f"<rect x='{lx + 6:.1f}' y='{y - 9:.1f}' width='20' height='10' fill='{m.colour}' "
                           f"fill-opacity='{max(m.opacity, 0.4):.2f}'/>")
            if m.marker is not None:
                out.append(_markers(np.array([lx + 16]), np.array([y - 4]), m))
            out.append(_text(lx + 30, y, m.label or "", anchor="start"))
        out.append("</g>")
        return "".join(out)


class Figure:
    """A grid of panels, ``width_px`` wide, ``panel_px`` high each, with an optional title above them."""

    def __init__(self, rows: int = 1, cols: int = 1, width_px: float = 800, panel_px: float = 260,
                 title: str = "", left_px: float = 80, right_px: float = 20, gap_px: float = 60) -> None:
        self.title = title
        top = 40 if title else 30
        self.width, self.height = width_px, top + rows * panel_px + 15
        pw = (width_px - cols * (left_px + right_px)) / cols
        self.axes = [[Axes((left_px + c * (left_px + right_px + pw), top + r * panel_px, pw, panel_px - gap_px))
                      for c in range(cols)] for r in range(rows)]

    def flat(self) -> list[Axes]:
        """The panels, row by row."""
        return [a for row in self.axes for a in row]

    def add(self, box: tuple[float, float, float, float]) -> Axes:
        """An extra panel at ``box`` (x, y, width, height in px), drawn after the grid's (an inset)."""
        extra = Axes(box)
        self.axes.append([extra])
        return extra

    def to_svg(self) -> str:
        """The figure as one SVG document."""
        parts = [f"<svg xmlns='http://www.w3.org/2000/svg' width='{self.width:.0f}' height='{self.height:.0f}' "
                 f"viewBox='0 0 {self.width:.0f} {self.height:.0f}' font-family='DejaVu Sans, Arial, sans-serif' "
                 f"font-size='{FONT}'><style>.grid{{stroke:#000;stroke-opacity:0.12;stroke-width:0.6}}</style>",
                 f"<rect width='{self.width:.0f}' height='{self.height:.0f}' fill='white'/>"]
        if self.title:
            parts.append(_text(self.width / 2, 20, self.title, size=FONT + 3, anchor="middle", cls="suptitle"))
        for i, ax in enumerate(self.flat()):
            parts.append(ax.svg(f"clip{i}"))
        parts.append("</svg>\n")
        return "".join(parts)

    def save(self, path: Path) -> str:
        """Write the figure atomically (temp file, then rename); returns the file name."""
        write_text_atomic(path, self.to_svg())
        return path.name


def _f(values: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(values, dtype=np.float64)


def _text(x: float, y: float, text: str, size: int = FONT, anchor: str = "start", cls: str | None = None) -> str:
    c = f" class='{cls}'" if cls else ""
    return (f"<text{c} x='{x:.1f}' y='{y:.1f}' font-size='{size}' text-anchor='{anchor}'>"
            f"{escape(text)}</text>")


def _coords(x: NDArray[np.float64], y: NDArray[np.float64]) -> str:
    return " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(x.tolist(), y.tolist()))


def _runs(ok: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """The [start, end) index ranges where ``ok`` holds."""
    edges = np.diff(np.r_[0, ok.astype(np.int8), 0])
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def _label(m: _Mark) -> str:
    return f" data-label={quoteattr(m.label)}" if m.label else ""


def _markers(x: NDArray[np.float64], y: NDArray[np.float64], m: _Mark) -> str:
    r = m.size / 2
    fill = m.colour
    stroke = m.fill or m.colour
    out = []
    for a, b in zip(x.tolist(), y.tolist()):
        if m.marker in ("o", "."):
            rr = r if m.marker == "o" else max(1.0, r * 0.6)
            out.append(f"<circle cx='{a:.1f}' cy='{b:.1f}' r='{rr:.1f}'/>")
        elif m.marker == "s":
            out.append(f"<rect x='{a - r:.1f}' y='{b - r:.1f}' width='{2 * r:.1f}' height='{2 * r:.1f}'/>")
        elif m.marker == "x":
            out.append(f"<path d='M{a - r:.1f},{b - r:.1f}L{a + r:.1f},{b + r:.1f}M{a - r:.1f},{b + r:.1f}"
                       f"L{a + r:.1f},{b - r:.1f}' fill='none' stroke='{m.colour}'/>")
        elif m.marker == "*":
            pts = []
            for k in range(10):
                rad = r if k % 2 == 0 else r * 0.45
                ang = math.pi / 2 + k * math.pi / 5
                pts.append(f"{a + rad * math.cos(ang):.1f},{b - rad * math.sin(ang):.1f}")
            out.append(f"<polygon points='{' '.join(pts)}'/>")
    return (f"<g class='markers' fill='{fill}' stroke='{stroke}' stroke-width='0.8' "
            f"fill-opacity='{m.opacity:.2f}'>{''.join(out)}</g>")


def _draw(m: _Mark, px: ToPixels, py: ToPixels, frame: tuple[float, float, float, float]) -> str:
    fx, _, fw, _ = frame
    if m.kind == "image":
        assert m.image is not None
        x0, x1 = px(m.xs)
        y1, y0 = py(m.ys)  # row 0 at y0, the bottom: the PNG's first row is the top
        data = b64encode(png(m.image[::-1])).decode("ascii")
        return (f"<image x='{min(x0, x1):.2f}' y='{min(y0, y1):.2f}' width='{abs(x1 - x0):.2f}' "
                f"height='{abs(y1 - y0):.2f}' preserveAspectRatio='none' style='image-rendering:pixelated' "
                f"href='data:image/png;base64,{data}'/>")
    if m.kind == "hline":
        level = float(py(m.ys)[0])
        return (f"<line x1='{fx:.1f}' y1='{level:.1f}' x2='{fx + fw:.1f}' y2='{level:.1f}' stroke='{m.colour}' "
                f"stroke-width='{m.width}'/>")
    x, y = px(m.xs), py(m.ys)
    if m.kind == "line":
        ok = np.isfinite(x) & np.isfinite(y)
        dash = f" stroke-dasharray='{m.dash}'" if m.dash else ""
        out = [f"<g class='series'{_label(m)}>"]
        for a, b in _runs(ok):
            keep = a + _decimate(x[a:b], y[a:b], int(fw)) if np.all(np.diff(x[a:b]) >= 0) else np.arange(a, b)
            out.append(f"<polyline fill='none' stroke='{m.colour}' stroke-width='{m.width}' "
                       f"stroke-opacity='{m.opacity:.2f}' stroke-linejoin='round'{dash} "
                       f"points='{_coords(x[keep], y[keep])}'/>")
        if m.marker is not None:
            out.append(_markers(x[ok], y[ok], m))
        out.append("</g>")
        return "".join(out)
    if m.kind == "points":
        ok = np.isfinite(x) & np.isfinite(y)
        return f"<g class='series'{_label(m)}>{_markers(x[ok], y[ok], m)}</g>"
    if m.kind == "segments":
        assert m.extra is not None
        ex, ey = px(m.extra[:, 0]), py(m.extra[:, 1])
        d = "".join(f"M{a:.1f},{b:.1f}L{c:.1f},{e:.1f}" for a, b, c, e in
                    zip(x.tolist(), y.tolist(), ex.tolist(), ey.tolist()))
        return (f"<path class='series'{_label(m)} fill='none' stroke='{m.colour}' stroke-width='{m.width}' "
                f"stroke-opacity='{m.opacity:.2f}' d='{d}'/>")
    if m.kind == "arrows":
        assert m.extra is not None
        norm = np.maximum(np.linalg.norm(m.extra, axis=1), 1e-12)
        ux, uy = m.extra[:, 0] / norm, -m.extra[:, 1] / norm  # screen y points down
        length = m.size
        tx, ty = x + ux * length, y + uy * length
        head = 0.35 * length
        parts = []
        for a, b, c, e, dx, dy in zip(x.tolist(), y.tolist(), tx.tolist(), ty.tolist(), ux.tolist(), uy.tolist()):
            lx, ly = c - head * (dx - 0.5 * dy), e - head * (dy + 0.5 * dx)
            rx, ry = c - head * (dx + 0.5 * dy), e - head * (dy - 0.5 * dx)
            parts.append(f"M{a:.1f},{b:.1f}L{c:.1f},{e:.1f}M{lx:.1f},{ly:.1f}L{c:.1f},{e:.1f}L{rx:.1f},{ry:.1f}")
        return (f"<path class='arrows' fill='none' stroke='{m.colour}' stroke-width='{m.width}' "
                f"d='{''.join(parts)}'/>")
    if m.kind == "band":
        assert m.extra is not None
        top = py(m.extra)
        ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(top)
        polys = []
        for a, b in _runs(ok):
            xs = np.r_[x[a:b], x[a:b][::-1]]
            ys = np.r_[top[a:b], y[a:b][::-1]]
            polys.append(f"<polygon points='{_coords(xs, ys)}'/>")
        return (f"<g class='series'{_label(m)} fill='{m.colour}' fill-opacity='{m.opacity:.2f}'>"
                f"{''.join(polys)}</g>")
    if m.kind == "errorbars":
        assert m.extra is not None
        lo, hi = py(m.extra[:, 0]), py(m.extra[:, 1])
        ok = np.isfinite(x) & np.isfinite(y)
        bars = "".join(f"M{a:.1f},{b:.1f}L{a:.1f},{c:.1f}M{a - 4:.1f},{b:.1f}L{a + 4:.1f},{b:.1f}"
                       f"M{a - 4:.1f},{c:.1f}L{a + 4:.1f},{c:.1f}"
                       for a, b, c in zip(x[ok].tolist(), lo[ok].tolist(), hi[ok].tolist())
                       if math.isfinite(b) and math.isfinite(c))
        line = _Mark("line", m.xs, m.ys, m.colour, m.width, label=None)
        return (f"<g class='series'{_label(m)}><path fill='none' stroke='{m.colour}' d='{bars}'/>"
                f"{_draw(line, px, py, frame)}{_markers(x[ok], y[ok], m)}</g>")
    if m.kind == "bars":
        base = float(py(np.array([0.0]))[0])
        rects = []
        for a, b, top in zip(x[:-1].tolist(), x[1:].tolist(), y[1:].tolist()):
            rects.append(f"<rect x='{a:.1f}' y='{min(top, base):.1f}' width='{max(b - a, 0.5):.1f}' "
                         f"height='{abs(base - top):.1f}'/>")
        return (f"<g class='series'{_label(m)} fill='{m.colour}' fill-opacity='{m.opacity:.2f}' stroke='white' "
                f"stroke-width='{m.width}'>{''.join(rects)}</g>")
    raise ValueError(f"unknown mark {m.kind!r}")
