"""The SVG figures against independent oracles: what a figure draws is read back through its own tick marks
(their data values and pixel positions), its PNG rasters through imageio's decoder."""

import base64
import math
import xml.etree.ElementTree as ET

import imageio.v3 as iio
import numpy as np
import pytest

from dezniro import plots
from dezniro.svg import Figure, nice_ticks, png, tick_label

NS = "{http://www.w3.org/2000/svg}"


def parsed(fig):
    return ET.fromstring(fig.to_svg())


def axis_maps(axes_el):
    """data -> pixel on each axis, fitted through the tick marks (their ``data-value`` and position)."""
    maps = {}
    for kind, pos in (("xtick", "x1"), ("ytick", "y1")):
        ticks = [t for t in axes_el.iter(f"{NS}line") if t.get("class") == kind]
        values = np.array([float(t.get("data-value")) for t in ticks])
        pixels = np.array([float(t.get(pos)) for t in ticks])
        maps[kind] = (values, pixels)
    return maps


def inverse(values, pixels, log=False):
    v = np.log10(values) if log else values
    slope, offset = np.polyfit(v, pixels, 1)
    return lambda p: (10.0 ** ((p - offset) / slope)) if log else (p - offset) / slope


def points_of(polyline):
    return np.array([[float(c) for c in pair.split(",")] for pair in polyline.get("points").split()])


def test_a_line_reads_back_through_its_ticks_to_half_a_pixel():
    t = np.linspace(0.0, 12.0, 150)
    y = 0.02 * np.sin(t) - 0.003
    fig = Figure(1, 1)
    ax = fig.flat()[0]
    ax.line(t, y, label="q1")
    root = parsed(fig)
    (axes,) = [g for g in root.iter(f"{NS}g") if g.get("class") == "axes"]
    maps = axis_maps(axes)
    fx, fy = inverse(*maps["xtick"]), inverse(*maps["ytick"])
    (series,) = [g for g in axes.iter(f"{NS}g") if g.get("data-label") == "q1"]
    pts = points_of(series.find(f"{NS}polyline"))
    assert len(pts) == len(t)
    per_px = {k: np.ptp(v) / np.ptp(p) for k, (v, p) in maps.items()}  # data units a pixel
    # coordinates are written to 0.1 px: each point within 0.15 px of its sample (ticks rounded too)
    np.testing.assert_allclose(fx(pts[:, 0]), t, atol=0.15 * abs(per_px["xtick"]))
    np.testing.assert_allclose(fy(pts[:, 1]), y, atol=0.15 * abs(per_px["ytick"]))
    # the data lies inside the frame: limits enclose the data
    frame = axes.find(f"{NS}rect")
    x0, w = float(frame.get("x")), float(frame.get("width"))
    assert x0 <= pts[:, 0].min() and pts[:, 0].max() <= x0 + w


def test_a_long_line_keeps_every_columns_extremes():
    """6000 noisy samples on a 720 px panel: the drawn points are fewer, and each pixel column's lowest and
    highest sample are among them (the line looks as if every sample were drawn)."""
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 12.0, 6000)
    y = np.cumsum(rng.normal(size=t.size))
    fig = Figure(1, 1)
    ax = fig.flat()[0]
    ax.line(t, y, label="noise")
    root = parsed(fig)
    (series,) = [g for g in root.iter(f"{NS}g") if g.get("data-label") == "noise"]
    pts = points_of(series.find(f"{NS}polyline"))
    assert len(pts) < len(t) / 2
    frame_w = ax.frame()[2]
    col = np.minimum(((t - t[0]) / (t[-1] - t[0]) * int(frame_w)).astype(int), int(frame_w) - 1)
    drawn_y = set(np.round(pts[:, 1], 1))
    _, (y0, y1) = ax.limits()
    fy, fh = ax.frame()[1], ax.frame()[3]
    to_px = lambda v: np.round(fy + fh - (v - y0) / (y1 - y0) * fh, 1)
    for c in range(0, int(frame_w), 37):
        seg = y[col == c]
        assert to_px(seg.max()) in drawn_y and to_px(seg.min()) in drawn_y


def test_a_log_axis_reads_back_as_decades():
    t = np.linspace(0.0, 1.0, 50)
    y = 10.0 ** np.linspace(-4, 0.3, 50)
    fig = Figure(1, 1)
    ax = fig.flat()[0]
    ax.line(t, y, label="e")
    ax.log_y = True
    root = parsed(fig)
    maps = axis_maps(root)
    values = maps["ytick"][0]
    assert np.allclose(np.log10(values), np.round(np.log10(values)))  # decades
    fy = inverse(*maps["ytick"], log=True)
    (series,) = [g for g in root.iter(f"{NS}g") if g.get("data-label") == "e"]
    pts = points_of(series.find(f"{NS}polyline"))
    np.testing.assert_allclose(np.log10(fy(pts[:, 1])), np.log10(y), atol=0.01)


def test_a_line_breaks_where_a_value_is_missing():
    fig = Figure(1, 1)
    ax = fig.flat()[0]
    ax.line([0, 1, 2, 3, 4], [1.0, 2.0, math.nan, 3.0, 4.0], label="gap")
    (series,) = [g for g in parsed(fig).iter(f"{NS}g") if g.get("data-label") == "gap"]
    assert [len(points_of(p)) for p in series.iter(f"{NS}polyline")] == [2, 2]


@pytest.mark.parametrize("lo,hi", [(0.0, 12.0), (-0.0123, 0.0211), (3.2, 3.21), (-1e5, 7.0), (0.5, 105.0),
                                   (-10.1, 10.1), (1e-7, 3e-7)])
def test_ticks_are_round_and_inside_the_range(lo, hi):
    ticks = nice_ticks(lo, hi)
    assert 3 <= len(ticks) <= 13
    assert lo - 1e-12 * abs(lo) <= ticks[0] and ticks[-1] <= hi + 1e-12 * abs(hi)
    step = np.diff(ticks)
    assert np.allclose(step, step[0])
    mantissa = step[0] / 10.0 ** math.floor(math.log10(step[0]))
    assert min(abs(mantissa - m) for m in (1.0, 2.0, 2.5, 5.0)) < 1e-9
    labels = [tick_label(v, step[0]) for v in ticks]
    assert len(set(labels)) == len(labels), labels  # enough decimals to tell them apart
    np.testing.assert_allclose([float(s) for s in labels], ticks, atol=step[0] * 1e-6)


@pytest.mark.parametrize("shape", [(1, 1), (7, 13), (33, 2), (5, 9, 3)])
def test_png_decodes_to_the_pixels_with_imageio(shape):
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, size=shape, dtype=np.uint8)
    decoded = iio.imread(png(img), extension=".png")
    np.testing.assert_array_equal(decoded, img)


def test_a_map_keeps_metres_square_and_its_extent():
    """An occupancy image over (-10, 10) x (-5, 5) m: the image spans the extent as the ticks read it, and a
    metre is as many pixels across as up."""

    class Grid:
        occupied = np.zeros((40, 80), dtype=bool)
        extent_m = (-10.0, 10.0, -5.0, 5.0)

    Grid.occupied[0, 0] = True  # the bottom-left cell
    fig = Figure(1, 1, width_px=760, panel_px=760)
    ax = fig.flat()[0]
    plots._show_map(ax, Grid())
    root = parsed(fig)
    maps = axis_maps(root)
    fx, fy = inverse(*maps["xtick"]), inverse(*maps["ytick"])
    image = root.find(f".//{NS}image")
    x, y, w, h = (float(image.get(k)) for k in ("x", "y", "width", "height"))
    np.testing.assert_allclose([fx(x), fx(x + w), fy(y + h), fy(y)], Grid.extent_m, atol=1e-6)
    assert w / 20.0 == pytest.approx(h / 10.0)
    raster = iio.imread(base64.b64decode(image.get("href").split(",", 1)[1]), extension=".png")
    assert raster[-1, 0] == 0 and raster[0, 0] == 255, "the map's row 0 is drawn at the bottom"


def test_labels_are_escaped_and_the_figure_is_well_formed():
    fig = Figure(1, 1, title="a < b & c")
    ax = fig.flat()[0]
    ax.line([0, 1], [0, 1], label="x > \"y\" & 'z'")
    ax.legend()
    root = parsed(fig)
    texts = [t.text for t in root.iter(f"{NS}text")]
    assert "a < b & c" in texts and "x > \"y\" & 'z'" in texts
    assert [g.get("data-label") for g in root.iter(f"{NS}g") if g.get("class") == "series"] == ["x > \"y\" & 'z'"]
