"""Probabilistic roadmaps (Kavraki et al. 1996), as the planning lab builds them.

Sampling is uniform over the map, rejecting occupied points, or Gaussian (Boor, Overmars & van der Stappen
1999): draw q1 uniformly and q2 ~ N(q1, σ²), keep the free one when exactly one of the pair is in collision,
so samples gather near obstacle boundaries and in narrow passages. Edges join every pair of nodes between
``min_dist_m`` and ``max_dist_m`` apart (a KD-tree finds them) whose straight segment is collision-free at
``resolution_m``. The roadmap is built once and answers any number of queries (the lab's multi-query point).

Lazy PRM (Bohlin & Kavraki 2000) builds the same candidate edges without checking them; a query searches
the shortest path over the edges not yet known blocked, checks only that path's unchecked edges, drops the
blocked ones and searches again, until a path's every edge is known free (or none is left). The answer is
the same shortest path as checking every edge first, for a fraction of the checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from dezniro import cache
from dezniro.plan.graph import Csr, dijkstra, path_to, shortest_tree
from dezniro.plan.grid import Checker
from dezniro.plan.near import within

Sampling = Literal["uniform", "gaussian", "obstacle"]

_HERE = Path(__file__).parent
# A roadmap's edges (checked or lazy) are a pure function of the checker, the nodes and the distances: kept
# on disk, so a plan or drive run again reads them back, the very edges, without the KD-tree and the checks
# (nor SciPy's spatial and sparse modules, 0.3 s to import).
ROADMAPS = cache.DiskCache("roadmap", cache.salt(
    [Path(__file__), _HERE / "graph.py", _HERE / "near.py", _HERE / "grid.py", _HERE / "clearance.py"],
    ("numpy", "scipy")))


def _roadmap_key(kind: bytes, cspace: Checker, nodes: NDArray[np.float64], *numbers: float) -> str | None:
    return ROADMAPS.key(kind, cspace.identity(), np.ascontiguousarray(nodes, dtype=float).tobytes(),
                        np.array(numbers, dtype=float).tobytes())


@dataclass(frozen=True)
class Samples:
    """Accepted (free) and rejected sample points [m], each of shape (n, 2)."""

    accepted: NDArray[np.float64]
    rejected: NDArray[np.float64]


def _uniform_points(cspace: Checker, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
    x0, x1, y0, y1 = cspace.extent_m
    return np.column_stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n)])


def sample_uniform(cspace: Checker, n: int, rng: np.random.Generator) -> Samples:
    """Draw ``n`` uniform points and reject the occupied ones."""
    pts = _uniform_points(cspace, n, rng)
    occ = cspace.is_occupied(pts)
    return Samples(accepted=pts[~occ], rejected=pts[occ])


def sample_gaussian(cspace: Checker, n_pairs: int, sigma_m: float, rng: np.random.Generator) -> Samples:
    """Boor et al.'s Gaussian sampling over ``n_pairs`` pairs; rejected holds every point not kept."""
    q1 = _uniform_points(cspace, n_pairs, rng)
    q2 = q1 + rng.normal(0.0, sigma_m, q1.shape)
    o1, o2 = cspace.is_occupied(q1), cspace.is_occupied(q2)
    keep1 = ~o1 & o2
    keep2 = o1 & ~o2
    accepted = np.concatenate([q1[keep1], q2[keep2]])
    rejected = np.concatenate([q1[~keep1], q2[~keep2]])
    return Samples(accepted=accepted, rejected=rejected)


def sample_obstacle(cspace: Checker, n: int, step_m: float, max_m: float, rng: np.random.Generator) -> Samples:
    """Obstacle-based sampling (Amato et al.'s OBPRM), the lab's proposal: every uniform draw that lands in an
    obstacle is pushed out along a random direction, ``step_m`` at a time up to ``max_m``, to the first free
    point, a node just outside the obstacle's surface; free draws are kept as they are. ``rejected`` holds
    the draws that found no free point within ``max_m``."""
    pts = _uniform_points(cspace, n, rng)
    occ = cspace.is_occupied(pts)
    inside = pts[occ]
    angle = rng.uniform(0.0, 2.0 * np.pi, len(inside))
    direction = np.column_stack([np.cos(angle), np.sin(angle)])
    pushed = inside.copy()
    found = np.zeros(len(inside), dtype=bool)
    for k in range(1, int(np.floor(max_m / step_m + 1e-9)) + 1):
        todo = np.flatnonzero(~found)
        if not len(todo):
            break
        candidate = inside[todo] + direction[todo] * (k * step_m)
        free = ~cspace.is_occupied(candidate)  # the map's outside counts as occupied
        pushed[todo[free]] = candidate[free]
        found[todo[free]] = True
    return Samples(accepted=np.concatenate([pts[~occ], pushed[found]]), rejected=inside[~found])


def isolated(roadmap: Roadmap, degree: int) -> NDArray[np.intp]:
    """The nodes with fewer than ``degree`` edges."""
    counts = np.bincount(roadmap.edges.ravel(), minlength=len(roadmap.nodes))
    return np.flatnonzero(counts < degree)


def resample_around(cspace: Checker, centres: NDArray[np.float64], per_node: int, radius_m: float,
                    rng: np.random.Generator) -> Samples:
    """The lab's other proposal, more samples where the roadmap is thin: ``per_node`` points drawn uniformly
    in a disc of ``radius_m`` about each of ``centres``; the free ones are accepted."""
    if not len(centres):
        return Samples(np.zeros((0, 2)), np.zeros((0, 2)))
    r = radius_m * np.sqrt(rng.uniform(0.0, 1.0, (len(centres), per_node)))
    angle = rng.uniform(0.0, 2.0 * np.pi, (len(centres), per_node))
    pts = (centres[:, None, :] + np.stack([r * np.cos(angle), r * np.sin(angle)], axis=-1)).reshape(-1, 2)
    occ = cspace.is_occupied(pts)
    return Samples(accepted=pts[~occ], rejected=pts[occ])


@dataclass(frozen=True)
class Roadmap:
    """Nodes [m] (n, 2), undirected edges (m, 2) of node indices, and their lengths [m]."""

    nodes: NDArray[np.float64]
    edges: NDArray[np.intp]
    lengths: NDArray[np.float64]
    min_dist_m: float
    max_dist_m: float
    resolution_m: float


def candidate_pairs(points: NDArray[np.float64], min_dist_m: float, max_dist_m: float) -> NDArray[np.intp]:
    """Index pairs (i < j) of points between min and max distance apart, from a KD-tree."""
    if len(points) < 2:
        return np.zeros((0, 2), dtype=np.intp)
    from scipy.spatial import cKDTree  # 0.14 s to import: the runs that build a roadmap

    pairs = cKDTree(points).query_pairs(max_dist_m, output_type="ndarray").astype(np.intp)
    x, y = points[:, 0], points[:, 1]
    d = np.hypot(x[pairs[:, 0]] - x[pairs[:, 1]], y[pairs[:, 0]] - y[pairs[:, 1]])
    return pairs[d >= min_dist_m]


def build_roadmap(
    cspace: Checker, nodes: NDArray[np.float64], min_dist_m: float, max_dist_m: float, resolution_m: float
) -> Roadmap:
    """Connect the nodes: every candidate pair whose segment is free in the C-space becomes an edge (a roadmap
    built before on the same checker and nodes is read back from disk, ``ROADMAPS``)."""
    key = _roadmap_key(b"checked", cspace, nodes, min_dist_m, max_dist_m, resolution_m)
    kept = ROADMAPS.arrays(key, "edges")
    if kept is not None and kept["edges"].ndim == 2:
        edges = kept["edges"].astype(np.intp)
    else:
        pairs = candidate_pairs(nodes, min_dist_m, max_dist_m)
        free = cspace.segments_free(nodes[pairs[:, 0]], nodes[pairs[:, 1]], resolution_m)
        edges = pairs[free]
        ROADMAPS.put(key, {"edges": _compact(edges, len(nodes))})
    lengths = np.linalg.norm(nodes[edges[:, 0]] - nodes[edges[:, 1]], axis=1)
    return Roadmap(nodes, edges, lengths, min_dist_m, max_dist_m, resolution_m)


def _compact(edges: NDArray[np.intp], n: int) -> NDArray[np.integer]:
    """Node indices as 32-bit integers where they fit (half the bytes on disk), else as they are."""
    return edges.astype(np.int32) if n < 2**31 else edges


def csr(n: int, edges: NDArray[np.intp], lengths: NDArray[np.float64]) -> Csr:
    """The symmetric weighted adjacency matrix of an undirected edge list (each edge both ways)."""
    rows = np.concatenate([edges[:, 0], edges[:, 1]])
    cols = np.concatenate([edges[:, 1], edges[:, 0]])
    return Csr.of(n, rows, cols, np.concatenate([lengths, lengths]))


@dataclass(frozen=True)
class Query:
    """A query's result: the path [m] (empty if none), its node indices in the extended graph, and its cost."""

    path: NDArray[np.float64]
    cost_m: float
    graph: Csr
    nodes: NDArray[np.float64]


def query(roadmap: Roadmap, cspace: Checker, start: NDArray[np.float64], goal: NDArray[np.float64]) -> Query:
    """Join start and goal to the roadmap and search it with Dijkstra; the roadmap itself is not changed.

    Start and goal connect to every visible node within ``max_dist_m`` (no minimum distance: a query point
    next to a node should still use it).
    """
    nodes = np.vstack([roadmap.nodes, start, goal])
    s, g = len(nodes) - 2, len(nodes) - 1
    extra = [np.zeros((0, 2), dtype=np.intp)]
    for q, idx in ((start, s), (goal, g)):
        near = within(roadmap.nodes, q, roadmap.max_dist_m)
        if len(near):
            ok = cspace.segments_free(np.repeat(q[None], len(near), axis=0), roadmap.nodes[near], roadmap.resolution_m)
            extra.append(np.column_stack([np.full(ok.sum(), idx), near[ok]]))
    direct = cspace.segments_free(start[None], goal[None], roadmap.resolution_m)[0] and \
        np.linalg.norm(goal - start) <= roadmap.max_dist_m
    if direct:
        extra.append(np.array([[s, g]], dtype=np.intp))
    edges = np.vstack([roadmap.edges, *extra])
    lengths = np.linalg.norm(nodes[edges[:, 0]] - nodes[edges[:, 1]], axis=1)
    graph = csr(len(nodes), edges, lengths)
    cost, order = dijkstra(graph.indptr, graph.indices, graph.weights, s, g)
    path = nodes[order] if order else np.zeros((0, 2))
    return Query(path=path, cost_m=cost, graph=graph, nodes=nodes)


class StartTree:
    """The roadmap searched once from a start (the one-to-many Dijkstra), then asked for any goal: a goal
    costs a pass over the nodes for those within reach, their visibility checks and a minimum, never another
    search.

    Each answer is the single query's (``query``): a path ends at its goal, so a goal is never a transit
    node, and the cheapest path to it is the cheapest node-plus-last-edge over the nodes it sees (or the
    direct segment from the start)."""

    def __init__(self, roadmap: Roadmap, cspace: Checker, start: NDArray[np.float64]) -> None:
        self.roadmap, self.cspace, self.start = roadmap, cspace, np.asarray(start, dtype=float)
        nodes = np.vstack([roadmap.nodes, self.start])
        s = len(nodes) - 1
        extra = [np.zeros((0, 2), dtype=np.intp)]
        near = self._near(self.start)
        if len(near):
            ok = cspace.segments_free(np.repeat(self.start[None], len(near), axis=0), roadmap.nodes[near],
                                      roadmap.resolution_m)
            extra.append(np.column_stack([np.full(ok.sum(), s), near[ok]]))
        edges = np.vstack([roadmap.edges, *extra])
        graph = csr(len(nodes), edges, np.linalg.norm(nodes[edges[:, 0]] - nodes[edges[:, 1]], axis=1))
        self.nodes, self.source = nodes, s
        self.cost, self.prev = shortest_tree(graph.indptr, graph.indices, graph.weights, s)

    def _near(self, q: NDArray[np.float64]) -> NDArray[np.intp]:
        return within(self.roadmap.nodes, q, self.roadmap.max_dist_m)

    def path(self, goal: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
        """The shortest path [m] from the start to ``goal`` through the roadmap, and its cost (inf: none)."""
        goal = np.asarray(goal, dtype=float)
        best, via = math.inf, -1
        near = self._near(goal)
        if len(near):
            ok = self.cspace.segments_free(np.repeat(goal[None], len(near), axis=0), self.roadmap.nodes[near],
                                           self.roadmap.resolution_m)
            seen = near[ok]
            if len(seen):
                total = np.array(self.cost)[seen] + np.linalg.norm(self.roadmap.nodes[seen] - goal, axis=1)
                k = int(np.argmin(total))
                best, via = float(total[k]), int(seen[k])
        direct = float(np.linalg.norm(goal - self.start))
        if direct <= self.roadmap.max_dist_m and direct < best and \
                self.cspace.segments_free(self.start[None], goal[None], self.roadmap.resolution_m)[0]:
            return np.vstack([self.start, goal]), direct
        if via < 0 or not math.isfinite(best):
            return np.zeros((0, 2)), math.inf
        return np.vstack([self.nodes[path_to(self.prev, self.source, via)], goal]), best


# Lazy PRM's first pass samples each candidate edge about this far apart [m]. The C-space obstacles a 1 m
# robot sees are at least 1 m across, so most edges that cross one are caught; the rest (those that clip a
# corner) are left to the exact check of the search. Only speed depends on it, never the answer.
PREFILTER_M = 1.0


def any_point_occupied(
    cspace: Checker, a: NDArray[np.float64], b: NDArray[np.float64], spacing_m: float,
    clear_a: NDArray[np.float64] | None = None, clear_b: NDArray[np.float64] | None = None,
    length: NDArray[np.float64] | None = None,
) -> NDArray[np.bool_]:
    """Whether any of the points about ``spacing_m`` apart on each segment a[i] → b[i] is in collision: such a
    segment is blocked; one with none may still be (only an exact check says it is free). ``clear_a`` and
    ``clear_b``: lengths [m] at each end known free already (the ends' clearances), left unsampled; ``length``:
    the segments' lengths, if the caller has them."""
    out = np.zeros(len(a), dtype=bool)
    if not len(a):
        return out
    d = b - a
    if length is None:
        length = np.hypot(d[:, 0], d[:, 1])
    lo = np.zeros(len(a)) if clear_a is None else np.minimum(clear_a, length)
    hi = length if clear_b is None else np.maximum(length - clear_b, lo)
    k = np.ceil((hi - lo) / spacing_m).astype(np.intp)
    u = np.divide(d, length[:, None], out=np.zeros_like(d), where=length[:, None] > 0)
    for n in np.unique(k[k > 0]):  # segments with the same number of points, broadcast together
        sel = np.flatnonzero(k == n)
        t = lo[sel, None] + (hi[sel] - lo[sel])[:, None] * ((np.arange(n) + 0.5) / n)[None, :]
        pts = np.empty((len(sel), n, 2))
        np.multiply(u[sel, 0, None], t, out=pts[..., 0])
        np.multiply(u[sel, 1, None], t, out=pts[..., 1])
        pts += a[sel, None, :]
        out[sel] = cspace.is_occupied(pts.reshape(-1, 2)).reshape(len(sel), n).any(axis=1)
    return out


@dataclass(frozen=True)
class LazyQuery:
    """A lazy query's result: the path [m] (empty if none), its cost, the candidate edges (the roadmap's and
    the query's), which of them were checked and found free or blocked, and how many searches it took."""

    path: NDArray[np.float64]
    cost_m: float
    nodes: NDArray[np.float64]
    edges: NDArray[np.intp]
    status: NDArray[np.int8]  # per edge: 0 never checked, 1 free, -1 blocked
    searches: int


def lazy_query(
    cspace: Checker, nodes: NDArray[np.float64], start: NDArray[np.float64], goal: NDArray[np.float64],
    min_dist_m: float, max_dist_m: float, resolution_m: float,
) -> LazyQuery:
    """Lazy PRM over ``nodes``: candidate edges as ``build_roadmap`` draws them, plus start and goal joined to
    every node within ``max_dist_m`` (and to each other), checked only when a shortest path uses them.
    Dijkstra is scipy's here (the lab's own runs in the checked roadmap's ``query``). A query answered before
    on the same checker, nodes and distances is read back from disk (``ROADMAPS``)."""
    key = _roadmap_key(b"lazy", cspace, nodes, *start, *goal, min_dist_m, max_dist_m, resolution_m)
    kept = ROADMAPS.arrays(key, "path", "cost", "edges", "status", "searches")
    all_nodes = np.vstack([nodes, start, goal])
    if kept is not None:
        return LazyQuery(path=kept["path"], cost_m=float(kept["cost"][0]), nodes=all_nodes,
                         edges=kept["edges"].astype(np.intp), status=kept["status"],
                         searches=int(kept["searches"][0]))
    answer = _lazy_query(cspace, nodes, start, goal, min_dist_m, max_dist_m, resolution_m)
    ROADMAPS.put(key, {"path": answer.path, "cost": np.array([answer.cost_m]),
                       "edges": _compact(answer.edges, len(all_nodes)), "status": answer.status,
                       "searches": np.array([answer.searches])})
    return answer


def _lazy_query(
    cspace: Checker, nodes: NDArray[np.float64], start: NDArray[np.float64], goal: NDArray[np.float64],
    min_dist_m: float, max_dist_m: float, resolution_m: float,
) -> LazyQuery:
    all_nodes = np.vstack([nodes, start, goal])
    s, g = len(all_nodes) - 2, len(all_nodes) - 1
    parts = [candidate_pairs(nodes, min_dist_m, max_dist_m)]
    if len(nodes):
        for q, idx in ((start, s), (goal, g)):
            near = within(nodes, q, max_dist_m)
            parts.append(np.column_stack([near, np.full(len(near), idx)]).astype(np.intp))
    if np.linalg.norm(goal - start) <= max_dist_m:
        parts.append(np.array([[s, g]], dtype=np.intp))
    edges = np.vstack(parts)  # each edge (i, j) with i < j, stored once (query_pairs gives i < j)
    # A cheap first pass: an edge with a point the checker calls occupied is blocked. With the exact check,
    # each node's clearance is known free along every edge from it, so only the rest of an edge is sampled.
    clearance = np.maximum(cspace.clearance(all_nodes), 0.0) if hasattr(cspace, "clearance") else None
    ca = clearance[edges[:, 0]] if clearance is not None else None
    cb = clearance[edges[:, 1]] if clearance is not None else None
    a, b = all_nodes[edges[:, 0]], all_nodes[edges[:, 1]]
    lengths = np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1])
    keep = ~any_point_occupied(cspace, a, b, PREFILTER_M, ca, cb, lengths)
    edges, lengths = edges[keep], lengths[keep]
    n = len(all_nodes)
    # The graph, undirected: each edge once (row < column), searched both ways; an edge is its CSR entry,
    # laid out here directly (edges grouped by row: a radix sort of the rows where they fit 16 bits).
    order = np.argsort(edges[:, 0].astype(np.uint16) if n < 2**16 else edges[:, 0], kind="stable")
    edges, lengths = edges[order], lengths[order]
    rows, cols = edges[:, 0], edges[:, 1]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n))])
    import scipy.sparse  # with csgraph below: lazy PRM's Dijkstra is scipy's

    graph = scipy.sparse.csr_matrix((lengths, cols, indptr), shape=(n, n))
    status = np.zeros(len(graph.data), dtype=np.int8)

    def entry(a: int, b: int) -> int:
        i, j = min(a, b), max(a, b)
        return int(indptr[i] + np.flatnonzero(cols[indptr[i] : indptr[i + 1]] == j)[0])

    from scipy.sparse.csgraph import dijkstra as csgraph_dijkstra  # 0.1 s to import (scipy.sparse.linalg): lazy PRM's

    searches = 0
    while True:
        searches += 1
        dist, pred = csgraph_dijkstra(graph, directed=False, indices=s, return_predecessors=True)
        found = np.isfinite(dist[g])
        if found:
            path_nodes = [g]
            while path_nodes[-1] != s:
                path_nodes.append(int(pred[path_nodes[-1]]))
            path_nodes.reverse()
            path_edges = np.array([entry(a, b) for a, b in zip(path_nodes[:-1], path_nodes[1:])])
            unknown = path_edges[status[path_edges] == 0]
        if not found or not len(unknown):
            result = all_nodes[path_nodes] if found else np.zeros((0, 2))
            return LazyQuery(result, float(dist[g]), all_nodes, np.column_stack([rows, cols]), status, searches)
        free = cspace.segments_free(all_nodes[rows[unknown]], all_nodes[cols[unknown]], resolution_m)
        status[unknown] = np.where(free, 1, -1)
        graph.data[unknown[~free]] = np.inf  # a blocked edge is dropped: its weight becomes infinite
