"""A reference for the optimal path length on a C-space: grid search with any-angle shortcutting.

Dijkstra (scipy.sparse.csgraph) over the free cell centres with 16-connectivity (the 8 neighbours and the
8 knight moves, each edge checked against the C-space), then greedy shortcutting of the grid path. The
16-connected grid distance overestimates a straight line by at most 2.7 %, and shortcutting removes most
of that, so the result is an upper bound on the optimum, typically within a few tenths of a percent.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra as csgraph_dijkstra

from dezniro.plan.grid import OccupancyMap
from dezniro.plan.paths import path_length, shortcut

_MOVES = [(1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)]  # half of the 16; edges are undirected


def reference_path(
    cspace: OccupancyMap, start: NDArray[np.float64], goal: NDArray[np.float64], resolution_m: float
) -> NDArray[np.float64]:
    """A near-optimal collision-free path (start and goal included), or an empty array if none exists."""
    ny, nx = cspace.shape
    free = ~cspace.occupied
    index = np.full(free.shape, -1, dtype=np.intp)
    iy, ix = np.nonzero(free)
    index[iy, ix] = np.arange(len(iy))
    centres = cspace.cell_centres(ix, iy)
    rows, cols = [], []
    for dx, dy in _MOVES:
        jx, jy = ix + dx, iy + dy
        ok = (jx >= 0) & (jx < nx) & (jy >= 0) & (jy < ny)
        ok[ok] = free[jy[ok], jx[ok]]
        a, b = np.flatnonzero(ok), index[jy[ok], jx[ok]]
        if abs(dx) + abs(dy) == 3:  # a knight move passes over two more cells: check the segment
            seg_ok = cspace.segments_free(centres[a], centres[b], resolution_m)
            a, b = a[seg_ok], b[seg_ok]
        rows.append(a)
        cols.append(b)
    r, c = np.concatenate(rows), np.concatenate(cols)
    w = np.linalg.norm(centres[r] - centres[c], axis=1)
    graph = scipy.sparse.csr_matrix((w, (r, c)), shape=(len(centres), len(centres)))
    (sx, gx), (sy, gy) = cspace.to_cell(np.array([start, goal])).__iter__()
    s, g = index[sy, sx], index[gy, gx]
    if s < 0 or g < 0:
        return np.zeros((0, 2))
    dist, pred = csgraph_dijkstra(graph, directed=False, indices=s, return_predecessors=True)
    if not np.isfinite(dist[g]):
        return np.zeros((0, 2))
    order = [g]
    while order[-1] != s:
        order.append(int(pred[order[-1]]))
    grid_path = np.vstack([start, centres[order[::-1]], goal])
    return shortcut(cspace, grid_path, resolution_m, densify_m=None)  # grid points are already dense


def reference_length_m(
    cspace: OccupancyMap, start: NDArray[np.float64], goal: NDArray[np.float64], resolution_m: float
) -> float:
    """Length [m] of ``reference_path`` (inf if the goal cannot be reached)."""
    path = reference_path(cspace, start, goal, resolution_m)
    return path_length(path) if len(path) else float("inf")
