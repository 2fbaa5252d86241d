"""A reference for the optimal path length on a C-space: grid search with any-angle shortcutting.

Dijkstra (scipy.sparse.csgraph) over the cell centres the checker calls free, with 16-connectivity (the 8
neighbours and the 8 knight moves, each edge checked with the checker), then greedy shortcutting of the grid
path with the same checker. The
16-connected grid distance overestimates a straight line by at most 2.7 %, and shortcutting removes most
of that, so the result is an upper bound on the optimum, typically within a few tenths of a percent.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dezniro import cache
from dezniro.plan.grid import Checker, OccupancyMap, grid_bytes
from dezniro.plan.paths import path_length, shortcut

_HERE = Path(__file__).parent
# The reference is a pure function of the grid, the checker, the query and the resolution: kept on disk, so
# a plan run again needs neither the search nor SciPy's sparse graphs (0.2 s to import) to measure its ratio.
REFERENCES = cache.DiskCache("reference", cache.salt(
    [Path(__file__), _HERE / "grid.py", _HERE / "clearance.py", _HERE / "paths.py"], ("numpy", "scipy")))

_MOVES = [(1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)]  # half of the 16; edges are undirected


def reference_path(
    grid: OccupancyMap, checker: Checker, start: NDArray[np.float64], goal: NDArray[np.float64],
    resolution_m: float,
) -> NDArray[np.float64]:
    """A near-optimal collision-free path (start and goal included) over ``grid``'s cells, every point and
    segment checked with ``checker`` (the grid itself for the lab's pixel check), or an empty array; one
    computed before on the same inputs is read back from disk (``REFERENCES``), the very numbers."""
    query = np.array([start, goal], dtype=float).tobytes() + np.float64(resolution_m).tobytes()
    key = REFERENCES.key(grid_bytes(grid), checker.identity(), query)
    kept = REFERENCES.arrays(key, "path")
    if kept is not None and kept["path"].ndim == 2:
        return np.asarray(kept["path"], dtype=float)
    path = _search(grid, checker, start, goal, resolution_m)
    REFERENCES.put(key, {"path": path})
    return path


def _search(
    grid: OccupancyMap, checker: Checker, start: NDArray[np.float64], goal: NDArray[np.float64],
    resolution_m: float,
) -> NDArray[np.float64]:
    ny, nx = grid.shape
    all_iy, all_ix = np.mgrid[0:ny, 0:nx]
    free = ~checker.is_occupied(grid.cell_centres(all_ix, all_iy))
    index = np.full(free.shape, -1, dtype=np.intp)
    iy, ix = np.nonzero(free)
    index[iy, ix] = np.arange(len(iy))
    centres = grid.cell_centres(ix, iy)
    exact = checker is not grid  # the lab's pixel check needs only the knight moves checked (below)
    # With the exact check, a move between two centres whose clearances add up to its length is free for sure
    # (the two discs cover it): only the others are checked.
    clearance = checker.clearance(centres) if exact and hasattr(checker, "clearance") else None
    rows, cols = [], []
    for dx, dy in _MOVES:
        jx, jy = ix + dx, iy + dy
        ok = (jx >= 0) & (jx < nx) & (jy >= 0) & (jy < ny)
        ok[ok] = free[jy[ok], jx[ok]]
        a, b = np.flatnonzero(ok), index[jy[ok], jx[ok]]
        if exact or abs(dx) + abs(dy) == 3:  # a knight move passes over two more cells: check the segment
            seg_ok = np.ones(len(a), dtype=bool)
            unsure = (np.flatnonzero(clearance[a] + clearance[b] < np.hypot(dx, dy) * grid.resolution_m)
                      if clearance is not None else np.arange(len(a)))
            seg_ok[unsure] = checker.segments_free(centres[a[unsure]], centres[b[unsure]], resolution_m)
            a, b = a[seg_ok], b[seg_ok]
        rows.append(a)
        cols.append(b)
    r, c = np.concatenate(rows), np.concatenate(cols)
    w = np.linalg.norm(centres[r] - centres[c], axis=1)
    import scipy.sparse  # with csgraph below, 0.2 s to import: the runs that search

    graph = scipy.sparse.csr_matrix((w, (r, c)), shape=(len(centres), len(centres)))
    (sx, gx), (sy, gy) = grid.to_cell(np.array([start, goal])).__iter__()
    s, g = index[sy, sx], index[gy, gx]
    if s < 0 or g < 0:
        return np.zeros((0, 2))
    from scipy.sparse.csgraph import dijkstra as csgraph_dijkstra  # 0.1 s to import: the runs that need it

    dist, pred = csgraph_dijkstra(graph, directed=False, indices=s, return_predecessors=True)
    if not np.isfinite(dist[g]):
        return np.zeros((0, 2))
    order = [g]
    while order[-1] != s:
        order.append(int(pred[order[-1]]))
    grid_path = np.vstack([start, centres[order[::-1]], goal])
    ends = checker.segments_free(grid_path[[0, -2]], grid_path[[1, -1]], resolution_m)
    if not ends.all():  # start or goal cannot see its own cell's centre
        return np.zeros((0, 2))
    return shortcut(checker, grid_path, resolution_m, densify_m=None)  # grid points are already dense


def reference_length_m(
    grid: OccupancyMap, checker: Checker, start: NDArray[np.float64], goal: NDArray[np.float64],
    resolution_m: float,
) -> float:
    """Length [m] of ``reference_path`` (inf if the goal cannot be reached)."""
    path = reference_path(grid, checker, start, goal, resolution_m)
    return path_length(path) if len(path) else float("inf")
