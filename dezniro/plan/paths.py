"""Paths as (n, 2) arrays of waypoints [m]: length, clearance, and shortcut smoothing."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dezniro.plan.grid import Checker, OccupancyMap


def path_length(path: NDArray[np.float64]) -> float:
    """Σ of segment lengths [m]."""
    path = np.asarray(path, dtype=float)
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0


def densify(path: NDArray[np.float64], step_m: float) -> NDArray[np.float64]:
    """Points along the path at most ``step_m`` apart (the waypoints included)."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return path.copy()
    d = np.diff(path, axis=0)
    n = np.maximum(1, np.ceil(np.linalg.norm(d, axis=1) / step_m).astype(np.intp))
    seg = np.repeat(np.arange(len(d)), n)
    k = np.arange(1, int(n.sum()) + 1) - np.repeat(np.cumsum(n) - n, n)  # 1 … n within each segment
    return np.concatenate([path[:1], path[:-1][seg] + d[seg] * (k / n[seg])[:, None]])


def clearance_along(original: OccupancyMap, points: NDArray[np.float64], robot_radius_m: float) -> NDArray[np.float64]:
    """Gap [m] between the robot's edge and the nearest obstacle cell of the original map at each point, or
    the map's edge if nearer (the outside of the map counts as occupied, as everywhere in planning).

    Exact point-to-square distances, minus the robot radius; negative means the robot would overlap an
    obstacle (or leave the map) by that much. The nearest obstacle square of a point in the map is one with
    a free neighbour (of its 8) on the point's side, so only those edge squares are measured, and only the
    ones that can be nearest (``_nearest_square_m``); a point inside an obstacle square is at 0.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    x0, x1, y0, y1 = original.extent_m
    border = np.minimum(np.minimum(pts[:, 0] - x0, x1 - pts[:, 0]), np.minimum(pts[:, 1] - y0, y1 - pts[:, 1]))
    occ = original.occupied
    framed = np.ones((occ.shape[0] + 2, occ.shape[1] + 2), dtype=bool)  # off the map: no free neighbour
    framed[1:-1, 1:-1] = occ
    ny, nx = occ.shape
    surrounded = np.ones_like(occ)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            surrounded &= framed[dy : dy + ny, dx : dx + nx]
    iy, ix = np.nonzero(occ & ~surrounded)
    if not len(ix):  # a map without obstacles: only its edge
        return np.asarray(border - robot_radius_m)
    obstacle = _nearest_square_m(original.cell_centres(ix, iy), original.resolution_m / 2, pts)
    obstacle[original.is_occupied(pts)] = 0.0
    return np.asarray(np.minimum(obstacle, border) - robot_radius_m)


CHUNK = 64  # points measured together against the squares that can be nearest to any of them


def _nearest_square_m(centres: NDArray[np.float64], half_m: float, pts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Each point's distance [m] to the nearest of the squares of half side ``half_m`` at ``centres``.

    In chunks of ``CHUNK`` points: the distances d0 of every square from the chunk's first point p0 bound the
    rest (a point p within R of p0 has its nearest square within min d0 + R, and that square lies within
    min d0 + 2R of p0), so each point is measured only against the squares within that bound of p0: along a
    path (consecutive points close) a handful, exactly the same minimum as measuring all of them."""
    out = np.empty(len(pts))
    for start in range(0, len(pts), CHUNK):
        chunk = pts[start : start + CHUNK]
        d0 = _distances(centres, half_m, chunk[:1])[0]
        reach = float(np.hypot(chunk[:, 0] - chunk[0, 0], chunk[:, 1] - chunk[0, 1]).max())
        near = centres[d0 <= d0.min() + 2 * reach + 4 * half_m * 1e-9]  # a nanometre's slack for rounding
        out[start : start + len(chunk)] = _distances(near, half_m, chunk).min(axis=1)
    return out


def _distances(centres: NDArray[np.float64], half_m: float, pts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distances [m] (len(pts), len(centres)) from each point to each square of half side ``half_m``."""
    gap = np.abs(centres[None, :, :] - pts[:, None, :]) - half_m
    return np.asarray(np.linalg.norm(np.maximum(gap, 0.0), axis=2))


def min_clearance_m(original: OccupancyMap, path: NDArray[np.float64], robot_radius_m: float) -> float:
    """Smallest ``clearance_along`` the path, densified to a quarter cell. A pixel C-space is exact only to
    about a pixel, so a planned path can come out slightly negative."""
    pts = densify(np.asarray(path, dtype=float), original.resolution_m / 4)
    return float(clearance_along(original, pts, robot_radius_m).min())


def shortcut(
    cspace: Checker, path: NDArray[np.float64], resolution_m: float, densify_m: float | None = 0.25
) -> NDArray[np.float64]:
    """Greedy shortcut smoothing (string pulling): from each kept waypoint jump to the farthest one in sight.

    The path is first densified to points ``densify_m`` apart, so shortcuts may start and end inside a long
    segment and not only at its ends (PRM's and RRT's zigzags). Deterministic, never longer than the input
    (triangle inequality), and every new segment is checked at ``resolution_m`` against the C-space.
    """
    path = np.asarray(path, dtype=float)
    if densify_m is not None and len(path) > 2:
        path = densify(path, densify_m)
    if len(path) <= 2:
        return path.copy()
    keep = [0]
    i = 0
    while i < len(path) - 1:
        k = cspace.farthest_free(path[i], path[i + 1 :], resolution_m)  # the farthest later waypoint in sight
        j = i + 1 + k if k >= 0 else i + 1
        keep.append(j)
        i = j
    return path[keep]
