"""Occupancy maps and their configuration space.

Conventions. A map is an image, row 0 at the top. Internally ``occupied[iy, ix]`` has iy increasing with
world y. Cell (ix, iy) covers x in [x0 + ix·s, x0 + (ix+1)·s) with s the resolution; the lab's
P_W = P_P · s + x0 gives the cell's lower-left corner and its centre is at (P_P + 0.5) · s + x0. For the lab's
map s = 0.0625 m (16 px/m) and x0 = y0 = −10.1 m: 324 px span −10.1 to +10.15 m (the lab's "20.2 m" rounds
20.25 m), and (0, 0) m lies in cell 161, whose centre is at −0.00625 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from dezniro import cache
from dezniro.errors import ScenarioError

Footprint = Literal["disc", "square"]
# A pixel darker than this (0..255) is occupied.
OCCUPIED_BELOW = 128


class Checker(Protocol):
    """What the planners check points and segments with: the exact disc (``dezniro.plan.clearance.DiscChecker``)
    or the lab's pixel C-space (``OccupancyMap``, checked every ``resolution_m``)."""

    @property
    def extent_m(self) -> tuple[float, float, float, float]: ...

    def is_occupied(self, xy: NDArray[np.float64]) -> NDArray[np.bool_]: ...

    def segments_free(
        self, a: NDArray[np.float64], b: NDArray[np.float64], resolution_m: float
    ) -> NDArray[np.bool_]: ...

    def segment_free(self, ax: float, ay: float, bx: float, by: float, resolution_m: float) -> bool:
        """``segments_free`` of one segment, on plain floats (a tree search checks one at a time)."""
        ...

    def farthest_free(self, a: NDArray[np.float64], targets: NDArray[np.float64], resolution_m: float) -> int:
        """The index of the last of ``targets`` whose segment from ``a`` is free, -1 if none (a shortcut's
        question)."""
        ...

    def identity(self) -> bytes:
        """What every answer of this checker depends on (its map, its robot): two checkers of equal identity
        answer alike, so an answer computed with one can be kept on disk under it (``dezniro.cache``)."""
        ...


@dataclass(frozen=True)
class OccupancyMap:
    """A boolean grid with its scale: ``occupied[iy, ix]``, ``resolution_m`` per cell, lower-left ``origin_m``."""

    occupied: NDArray[np.bool_]
    resolution_m: float
    origin_m: tuple[float, float]

    @property
    def shape(self) -> tuple[int, int]:
        ny, nx = self.occupied.shape
        return int(ny), int(nx)

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the map [m]."""
        ny, nx = self.shape
        x0, y0 = self.origin_m
        return x0, x0 + nx * self.resolution_m, y0, y0 + ny * self.resolution_m

    def to_cell(self, xy: NDArray[np.float64]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Cell indices (ix, iy) of world points, shape (..., 2) [m]."""
        xy = np.asarray(xy, dtype=float)
        ix = np.floor((xy[..., 0] - self.origin_m[0]) / self.resolution_m).astype(np.intp)
        iy = np.floor((xy[..., 1] - self.origin_m[1]) / self.resolution_m).astype(np.intp)
        return ix, iy

    def cell_centres(self, ix: NDArray[np.intp], iy: NDArray[np.intp]) -> NDArray[np.float64]:
        """World centres [m] of cells, shape (..., 2)."""
        x = self.origin_m[0] + (np.asarray(ix) + 0.5) * self.resolution_m
        y = self.origin_m[1] + (np.asarray(iy) + 0.5) * self.resolution_m
        return np.stack([x, y], axis=-1)

    def is_occupied(self, xy: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Occupancy of world points; anything outside the map counts as occupied."""
        ix, iy = self.to_cell(xy)
        ny, nx = self.shape
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        out = np.ones(ix.shape, dtype=bool)
        out[inside] = self.occupied[iy[inside], ix[inside]]
        return out

    def identity(self) -> bytes:
        """The checker's identity (``Checker.identity``): the grid's cells and scale."""
        return b"pixels" + grid_bytes(self)

    def occupied_at(self, x_m: float, y_m: float) -> bool:
        """``is_occupied`` of one point, on floats: the same cell by the same arithmetic."""
        ix = math.floor((x_m - self.origin_m[0]) / self.resolution_m)
        iy = math.floor((y_m - self.origin_m[1]) / self.resolution_m)
        ny, nx = self.occupied.shape
        return not (0 <= ix < nx and 0 <= iy < ny) or bool(self.occupied[iy, ix])

    def segment_free(self, ax: float, ay: float, bx: float, by: float, resolution_m: float) -> bool:
        """``segments_free`` of one segment."""
        return bool(self.segments_free(np.array([[ax, ay]]), np.array([[bx, by]]), resolution_m)[0])

    def farthest_free(self, a: NDArray[np.float64], targets: NDArray[np.float64], resolution_m: float) -> int:
        """The last of ``targets`` visible from ``a`` (-1 if none): every segment checked at once."""
        targets = np.asarray(targets, dtype=float).reshape(-1, 2)
        visible = np.flatnonzero(self.segments_free(np.repeat(np.asarray(a, dtype=float)[None], len(targets), axis=0),
                                                    targets, resolution_m))
        return int(visible[-1]) if visible.size else -1

    def segments_free(
        self, a: NDArray[np.float64], b: NDArray[np.float64], resolution_m: float, chunk_points: int = 250_000
    ) -> NDArray[np.bool_]:
        """Whether each straight segment a[i] → b[i] is collision-free, checked every ``resolution_m``.

        Every segment gets ceil(length / resolution) + 1 evenly spaced points, ends included; a point is in
        collision if its cell is occupied or it lies outside the map. Vectorised over all segments at once
        (1-D arrays in cell units, one gather into the flattened grid), in chunks to bound memory.
        """
        a = np.atleast_2d(np.asarray(a, dtype=float))
        b = np.atleast_2d(np.asarray(b, dtype=float))
        ny, nx = self.shape
        flat = self.occupied.ravel()
        # Positions in cell units, so a cell index is the floor of the coordinate.
        ax = (a[:, 0] - self.origin_m[0]) / self.resolution_m
        ay = (a[:, 1] - self.origin_m[1]) / self.resolution_m
        dx = (b[:, 0] - self.origin_m[0]) / self.resolution_m - ax
        dy = (b[:, 1] - self.origin_m[1]) / self.resolution_m - ay
        counts = np.ceil(np.linalg.norm(b - a, axis=1) / resolution_m).astype(np.intp) + 1
        free = np.empty(len(a), dtype=bool)
        lo = 0
        while lo < len(a):
            cum = np.cumsum(counts[lo:])
            hi = lo + max(1, int(np.searchsorted(cum, chunk_points)))
            n = counts[lo:hi]
            starts = np.cumsum(n) - n
            step = np.repeat(1.0 / np.maximum(n - 1, 1), n)
            frac = (np.arange(int(n.sum()), dtype=float) - np.repeat(starts, n)) * step
            px = np.repeat(ax[lo:hi], n) + np.repeat(dx[lo:hi], n) * frac
            py = np.repeat(ay[lo:hi], n) + np.repeat(dy[lo:hi], n) * frac
            ix = np.floor(px).astype(np.intp)
            iy = np.floor(py).astype(np.intp)
            outside = (ix < 0) | (ix >= nx) | (iy < 0) | (iy >= ny)
            hit = outside | flat[np.where(outside, 0, iy * nx + ix)]
            free[lo:hi] = ~np.logical_or.reduceat(hit, starts)
            lo = hi
        return free


def load_map(path: Path, resolution_m: float, origin_m: tuple[float, float]) -> OccupancyMap:
    """Read a map image (PNG or any format imageio reads); dark pixels are occupied.

    Raises:
        ScenarioError: the file is missing or unreadable, or the scale is not positive.
    """
    if not resolution_m > 0:
        raise ScenarioError(f"map {path}: resolution_m_per_px must be > 0, got {resolution_m}")
    if not path.is_file():
        raise ScenarioError(f"map {path}: no such file")
    try:
        import imageio.v3 as iio  # a map file's reader, imported by the runs that read one

        image = np.asarray(iio.imread(path))
    except Exception as err:  # imageio raises several types for unreadable files, with install hints after
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ScenarioError(f"map {path}: cannot read the image: {first}") from err
    # Brightness in 0..1 whatever the bit depth: a 1-bit image reads as booleans (True is white), 8- and
    # 16-bit as integers up to their type's maximum, a float image as 0..1.
    if image.dtype == bool:
        brightness = image.astype(float)
    elif np.issubdtype(image.dtype, np.integer):
        brightness = image.astype(float) / float(np.iinfo(image.dtype).max)
    else:
        brightness = image.astype(float)
    if brightness.ndim == 3:  # grey + alpha (LA): the grey; RGB or RGBA: the mean of the colours
        brightness = brightness[..., 0] if brightness.shape[2] == 2 else brightness[..., :3].mean(axis=2)
    if brightness.ndim != 2 or min(brightness.shape) < 2:
        raise ScenarioError(f"map {path}: expected a 2-D image, got shape {image.shape}")
    occupied = np.asarray(brightness < OCCUPIED_BELOW / 255)[::-1].copy()  # row 0 of the image is the top
    return OccupancyMap(occupied=occupied, resolution_m=float(resolution_m), origin_m=origin_m)


def footprint_mask(kind: Footprint, width_m: float, resolution_m: float) -> NDArray[np.bool_]:
    """The structuring element of a robot footprint: a square of side ``width_m`` or a disc of that diameter.

    For the lab (1.0 m at 16 px/m): a 16 x 16 square, and a disc of radius 8 px (17 x 17 cells).
    """
    if kind == "square":
        side = max(1, round(width_m / resolution_m))
        return np.ones((side, side), dtype=bool)
    radius = width_m / 2 / resolution_m
    r = int(np.floor(radius))
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    return np.asarray(xx**2 + yy**2 <= radius**2)


def dilate(grid: OccupancyMap, kind: Footprint, width_m: float) -> OccupancyMap:
    """The C-space of a robot of this footprint: obstacles grown by the mask (scipy.ndimage).

    A disc grows by the Euclidean distance transform instead of a dilation with its mask: a cell is within
    the disc of an obstacle cell exactly when its squared distance in cells to the nearest one is at most the
    radius squared, which is the mask's own rule, so the result is the same cells (a test checks it against
    ``binary_dilation``) in a fifth of the time on the lab's map.

    The C-space is a pure function of the grid and the robot: it is kept on disk (``dezniro.cache``), so a
    map dilated before is read back, the very cells, without scipy.ndimage (0.3 s to import).
    """
    key = GRIDS.key(b"cspace", grid_bytes(grid), repr((kind, width_m)).encode())
    kept = GRIDS.arrays(key, "occupied")
    if kept is not None and kept["occupied"].shape == grid.shape:
        return OccupancyMap(occupied=kept["occupied"].astype(bool), resolution_m=grid.resolution_m,
                            origin_m=grid.origin_m)
    from scipy import ndimage  # 0.3 s to import: the runs that plan import it, not every run

    if kind == "disc" and grid.occupied.any():
        radius = width_m / 2 / grid.resolution_m
        squared = np.rint(ndimage.distance_transform_edt(~grid.occupied) ** 2)  # integers: exact
        grown = squared <= radius**2
    else:
        grown = ndimage.binary_dilation(grid.occupied, structure=footprint_mask(kind, width_m, grid.resolution_m))
    GRIDS.put(key, {"occupied": np.asarray(grown, dtype=bool)})
    return OccupancyMap(occupied=np.asarray(grown), resolution_m=grid.resolution_m, origin_m=grid.origin_m)


GRIDS = cache.DiskCache("grids", cache.salt([Path(__file__), Path(__file__).with_name("clearance.py")],
                                            ("numpy", "scipy")))


def grid_bytes(grid: OccupancyMap) -> bytes:
    """What a grid's derived grids depend on: its cells, shape, resolution and origin."""
    cells = np.ascontiguousarray(grid.occupied, dtype=bool)
    return cells.tobytes() + repr((cells.shape, grid.resolution_m, grid.origin_m)).encode()
