"""Exact collision checks of a disc robot against a map's obstacles, from a Euclidean distance field.

The lab checks a path against the C-space (the map dilated by the robot's footprint as pixels) every pixel
along each segment: exact only to about a pixel, so a planned path can overlap an obstacle by a few
centimetres. ``DiscChecker`` checks the disc itself against the obstacle *squares* of the original map:

- The distance field ``scipy.ndimage.distance_transform_edt`` is taken on a lattice ``REFINE`` = 4 times
  finer than the map, whose points include every square's corners, where it is exact: the point of an
  obstacle square nearest a lattice point is itself a lattice point (a corner, or the foot on the edge facing
  it, which shares the lattice point's coordinate). The map's outside counts as an obstacle, as in
  ``OccupancyMap.is_occupied``.
- The clearance of any point p (distance to the nearest obstacle minus the radius) is bounded below by
  field(g) − |p − g| at its nearest lattice point g (distance is 1-Lipschitz): never above the truth, and
  below it by at most twice |p − g| (2.2 cm on the lab's map; 0 on the lattice).
- A segment is checked by conservative advancement from both ends: from a point with clearance c, the next
  c metres along the segment are free, so the check steps by the clearance itself (one step in open space,
  short steps only beside an obstacle) and stops where the clearance falls below ``min_step_m``. A segment it
  calls free is free for the disc; one it calls blocked may pass within ``min_step_m`` of an obstacle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dezniro.plan.grid import GRIDS, OccupancyMap, grid_bytes

REFINE = 4  # lattice points per map cell along each axis
SCALAR_BELOW = 4  # segments_free checks this few segments one by one on plain floats
PREFILTER_POINTS = 24  # farthest_free's points along each segment, to rule some out before checking any


@dataclass(frozen=True)
class DistanceField:
    """Distance [m] from every point of a lattice ``REFINE`` times finer than the map (cell centres, corners
    and edge points among its points) to the nearest obstacle square or the map's outside:
    ``distance[j, i]`` at ``origin_m`` + (i, j)·``spacing_m``."""

    distance: NDArray[np.float64]
    spacing_m: float
    origin_m: tuple[float, float]

    @classmethod
    def of(cls, grid: OccupancyMap) -> DistanceField:
        """The field of a map: obstacle squares (and a frame of one cell outside the map) marked on the
        lattice, then scipy's exact Euclidean distance transform; kept on disk (``dezniro.cache``) like the
        C-space, so a map's field computed before is read back without scipy.ndimage."""
        key = GRIDS.key(b"distance", grid_bytes(grid))
        kept = GRIDS.arrays(key, "distance", "spacing", "origin")
        if kept is not None:
            x, y = kept["origin"].tolist()
            return cls(kept["distance"], float(kept["spacing"][0]), (x, y))
        from scipy import ndimage  # 0.3 s to import

        ny, nx = grid.shape
        framed = np.ones((ny + 2, nx + 2), dtype=bool)
        framed[1:-1, 1:-1] = grid.occupied
        k = REFINE
        # Lattice point (j, i) sits at k·cell + offset; a closed square covers its (k + 1)² lattice points.
        lattice = np.zeros((k * (ny + 2) + 1, k * (nx + 2) + 1), dtype=bool)
        cells = np.zeros_like(lattice)
        cells[: k * (ny + 2) : k, : k * (nx + 2) : k] = framed  # each square's lower-left lattice point
        lattice = ndimage.binary_dilation(cells, structure=np.ones((k + 1, k + 1), dtype=bool), origin=-(k // 2))
        s = grid.resolution_m
        distance = ndimage.distance_transform_edt(~lattice, sampling=s / k)
        field = cls(np.asarray(distance, dtype=float), s / k, (grid.origin_m[0] - s, grid.origin_m[1] - s))
        GRIDS.put(key, {"distance": field.distance, "spacing": np.array([field.spacing_m]),
                        "origin": np.array(field.origin_m)})
        return field

    def at(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """A lower bound of the distance [m] from each point p to the nearest obstacle: field(g) − |p − g| at
        the nearest lattice point g (distance is 1-Lipschitz); 0 outside the field."""
        xy = np.asarray(xy, dtype=float)
        h = self.spacing_m
        fx = (xy[..., 0] - self.origin_m[0]) / h
        fy = (xy[..., 1] - self.origin_m[1]) / h
        i = np.rint(fx)
        j = np.rint(fy)
        ny, nx = self.distance.shape
        inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
        flat = np.where(inside, j * nx + i, 0).astype(np.intp)
        bound = self.distance.ravel()[flat] - h * np.hypot(fx - i, fy - j)
        return np.where(inside, np.maximum(bound, 0.0), 0.0)


class DiscChecker:
    """Collision checks of a disc of ``radius_m`` against a map's obstacles (see the module's docstring)."""

    def __init__(self, grid: OccupancyMap, radius_m: float, field: DistanceField | None = None,
                 min_step_m: float | None = None) -> None:
        """``field``: the map's distance field if already computed (it depends on the map alone)."""
        self.field = field if field is not None else DistanceField.of(grid)
        self.radius_m = float(radius_m)
        self.min_step_m = float(min_step_m if min_step_m is not None else grid.resolution_m / 16)
        self._identity = b"disc" + grid_bytes(grid) + repr((self.radius_m, self.min_step_m)).encode()
        self.extent_m = grid.extent_m
        # Point tests on a boolean lattice: a point is free if its nearest lattice point's distance, less the
        # farthest a point can be from its nearest lattice point (half the spacing's diagonal), clears the disc.
        self._free = (self.field.distance - self.field.spacing_m / math.sqrt(2)).ravel() >= self.radius_m
        self._ny, self._nx = self.field.distance.shape
        self._flat = self.field.distance.ravel()
        self._cells = self._flat.data  # indexed one point at a time: a Python float, not a numpy scalar
        self._along = np.linspace(0.0, 1.0, PREFILTER_POINTS)

    def segment_free(self, ax: float, ay: float, bx: float, by: float, resolution_m: float | None = None) -> bool:
        """``segments_free`` of one segment, on plain floats: the same advancement from both ends, each
        point's ``clearance`` written out (the hot loop of every tree search)."""
        length = math.hypot(bx - ax, by - ay)
        ux, uy = ((bx - ax) / length, (by - ay) / length) if length > 0 else (0.0, 0.0)
        h, (ox, oy) = self.field.spacing_m, self.field.origin_m
        nx, ny, cells, radius, min_step = self._nx, self._ny, self._cells, self.radius_m, self.min_step_m
        lo, hi = 0.0, length
        while True:
            fx, fy = (ax + ux * lo - ox) / h, (ay + uy * lo - oy) / h
            i, j = round(fx), round(fy)
            if not (0 <= i < nx and 0 <= j < ny):
                return False
            c_lo = max(cells[j * nx + i] - h * math.hypot(fx - i, fy - j), 0.0) - radius
            fx, fy = (ax + ux * hi - ox) / h, (ay + uy * hi - oy) / h
            i, j = round(fx), round(fy)
            if not (0 <= i < nx and 0 <= j < ny):
                return False
            c_hi = max(cells[j * nx + i] - h * math.hypot(fx - i, fy - j), 0.0) - radius
            if c_lo < min_step or c_hi < min_step:
                return False
            lo += c_lo
            hi -= c_hi
            if lo >= hi:
                return True

    def farthest_free(self, a: NDArray[np.float64], targets: NDArray[np.float64], resolution_m: float) -> int:
        """The index of the last of ``targets`` the disc can sweep to from ``a`` (-1 if none): a shortcut's
        question. The targets are tried from the last, each with ``segment_free``; first, one numpy pass marks
        the segments that surely overlap an obstacle (one of ``PREFILTER_POINTS`` points along them whose
        distance's upper bound field(g) + |p − g| is below the radius: truly inside, so ``segment_free`` would
        say blocked too) and those are skipped: the same answer, with one or two checks instead of dozens."""
        targets = np.asarray(targets, dtype=float).reshape(-1, 2)
        ax, ay = float(a[0]), float(a[1])
        if len(targets) > SCALAR_BELOW:
            f = self.field
            h = f.spacing_m
            fx = (ax - f.origin_m[0] + np.outer(targets[:, 0] - ax, self._along)) / h
            fy = (ay - f.origin_m[1] + np.outer(targets[:, 1] - ay, self._along)) / h
            i = np.clip(np.rint(fx), 0, self._nx - 1)
            j = np.clip(np.rint(fy), 0, self._ny - 1)
            # Any lattice point g bounds the distance from above (1-Lipschitz), the clipped one included.
            upper = self._flat[(j * self._nx + i).astype(np.intp)] + h * np.hypot(fx - i, fy - j)
            candidates = np.flatnonzero(~(upper < self.radius_m).any(axis=1))[::-1].tolist()
        else:
            candidates = list(range(len(targets)))[::-1]
        for k in candidates:
            if self.segment_free(ax, ay, float(targets[k, 0]), float(targets[k, 1])):
                return k
        return -1

    def identity(self) -> bytes:
        """The checker's identity (``Checker.identity``): the map's cells and scale, the radius, the step."""
        return self._identity

    def clearance(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """A lower bound of each point's clearance [m]: its distance to the nearest obstacle minus the radius."""
        return self.field.at(xy) - self.radius_m

    def is_occupied(self, xy: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether the disc centred at each point may touch an obstacle: a boolean lattice lookup, as
        conservative as ``clearance`` at its worst (a point it calls free has clearance ≥ 0)."""
        xy = np.asarray(xy, dtype=float)
        f = self.field
        ny, nx = f.distance.shape
        # Clipped to the lattice's border, which lies in the frame of obstacle outside the map: not free.
        i = np.clip(np.rint((xy[..., 0] - f.origin_m[0]) / f.spacing_m), 0, nx - 1).astype(np.intp)
        j = np.clip(np.rint((xy[..., 1] - f.origin_m[1]) / f.spacing_m), 0, ny - 1).astype(np.intp)
        return np.asarray(~self._free[j * nx + i])

    def segments_free(
        self, a: NDArray[np.float64], b: NDArray[np.float64], resolution_m: float | None = None
    ) -> NDArray[np.bool_]:
        """Whether the disc can sweep each segment a[i] → b[i] without touching an obstacle; conservative
        advancement from both ends at once, vectorised over the segments (``resolution_m`` is unused: the
        check steps by the clearance)."""
        a = np.atleast_2d(np.asarray(a, dtype=float))
        b = np.atleast_2d(np.asarray(b, dtype=float))
        if len(a) <= SCALAR_BELOW:  # a planner's one segment at a time: plain floats beat numpy's call overhead
            return np.array([self.segment_free(*ai, *bi) for ai, bi in zip(a.tolist(), b.tolist())], dtype=bool)
        length = np.linalg.norm(b - a, axis=1)
        u = np.divide(b - a, length[:, None], out=np.zeros_like(a), where=length[:, None] > 0)
        free = np.zeros(len(a), dtype=bool)
        idx = np.arange(len(a))
        lo = np.zeros(len(a))  # [0, lo] is known free from a's end
        hi = length.copy()  # [hi, length] is known free from b's end
        while len(idx):
            p = a[idx] + u[idx] * lo[:, None]
            q = a[idx] + u[idx] * hi[:, None]
            c_lo = self.clearance(p)
            c_hi = self.clearance(q)
            blocked = (c_lo < self.min_step_m) | (c_hi < self.min_step_m)
            lo = lo + c_lo
            hi = hi - c_hi
            done = ~blocked & (lo >= hi)
            free[idx[done]] = True
            keep = ~blocked & ~done
            idx, lo, hi = idx[keep], lo[keep], hi[keep]
        return free
