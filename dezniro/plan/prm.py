"""Probabilistic roadmaps (Kavraki et al. 1996), as the planning lab builds them.

Sampling is uniform over the map, rejecting occupied points, or Gaussian (Boor, Overmars & van der Stappen
1999): draw q1 uniformly and q2 ~ N(q1, σ²), keep the free one when exactly one of the pair is in collision,
so samples gather near obstacle boundaries and in narrow passages. Edges join every pair of nodes between
``min_dist_m`` and ``max_dist_m`` apart (a KD-tree finds them) whose straight segment is collision-free at
``resolution_m``. The roadmap is built once and answers any number of queries (the lab's multi-query point).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from dezniro.plan.graph import dijkstra
from dezniro.plan.grid import OccupancyMap

Sampling = Literal["uniform", "gaussian"]


@dataclass(frozen=True)
class Samples:
    """Accepted (free) and rejected sample points [m], each of shape (n, 2)."""

    accepted: NDArray[np.float64]
    rejected: NDArray[np.float64]


def _uniform_points(cspace: OccupancyMap, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
    x0, x1, y0, y1 = cspace.extent_m
    return np.column_stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n)])


def sample_uniform(cspace: OccupancyMap, n: int, rng: np.random.Generator) -> Samples:
    """Draw ``n`` uniform points and reject the occupied ones."""
    pts = _uniform_points(cspace, n, rng)
    occ = cspace.is_occupied(pts)
    return Samples(accepted=pts[~occ], rejected=pts[occ])


def sample_gaussian(cspace: OccupancyMap, n_pairs: int, sigma_m: float, rng: np.random.Generator) -> Samples:
    """Boor et al.'s Gaussian sampling over ``n_pairs`` pairs; rejected holds every point not kept."""
    q1 = _uniform_points(cspace, n_pairs, rng)
    q2 = q1 + rng.normal(0.0, sigma_m, q1.shape)
    o1, o2 = cspace.is_occupied(q1), cspace.is_occupied(q2)
    keep1 = ~o1 & o2
    keep2 = o1 & ~o2
    accepted = np.concatenate([q1[keep1], q2[keep2]])
    rejected = np.concatenate([q1[~keep1], q2[~keep2]])
    return Samples(accepted=accepted, rejected=rejected)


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
    pairs = cKDTree(points).query_pairs(max_dist_m, output_type="ndarray").astype(np.intp)
    d = np.linalg.norm(points[pairs[:, 0]] - points[pairs[:, 1]], axis=1)
    return pairs[d >= min_dist_m]


def build_roadmap(
    cspace: OccupancyMap, nodes: NDArray[np.float64], min_dist_m: float, max_dist_m: float, resolution_m: float
) -> Roadmap:
    """Connect the nodes: every candidate pair whose segment is free in the C-space becomes an edge."""
    pairs = candidate_pairs(nodes, min_dist_m, max_dist_m)
    free = cspace.segments_free(nodes[pairs[:, 0]], nodes[pairs[:, 1]], resolution_m)
    edges = pairs[free]
    lengths = np.linalg.norm(nodes[edges[:, 0]] - nodes[edges[:, 1]], axis=1)
    return Roadmap(nodes, edges, lengths, min_dist_m, max_dist_m, resolution_m)


def csr(n: int, edges: NDArray[np.intp], lengths: NDArray[np.float64]) -> scipy.sparse.csr_matrix:
    """The symmetric weighted adjacency matrix of an undirected edge list."""
    rows = np.concatenate([edges[:, 0], edges[:, 1]])
    cols = np.concatenate([edges[:, 1], edges[:, 0]])
    return scipy.sparse.csr_matrix((np.concatenate([lengths, lengths]), (rows, cols)), shape=(n, n))


@dataclass(frozen=True)
class Query:
    """A query's result: the path [m] (empty if none), its node indices in the extended graph, and its cost."""

    path: NDArray[np.float64]
    cost_m: float
    graph: scipy.sparse.csr_matrix
    nodes: NDArray[np.float64]


def query(roadmap: Roadmap, cspace: OccupancyMap, start: NDArray[np.float64], goal: NDArray[np.float64]) -> Query:
    """Join start and goal to the roadmap and search it with Dijkstra; the roadmap itself is not changed.

    Start and goal connect to every visible node within ``max_dist_m`` (no minimum distance: a query point
    next to a node should still use it).
    """
    nodes = np.vstack([roadmap.nodes, start, goal])
    s, g = len(nodes) - 2, len(nodes) - 1
    extra = [np.zeros((0, 2), dtype=np.intp)]
    tree = cKDTree(roadmap.nodes) if len(roadmap.nodes) else None
    for q, idx in ((start, s), (goal, g)):
        near = np.array(tree.query_ball_point(q, roadmap.max_dist_m), dtype=np.intp) if tree else np.zeros(0, np.intp)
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
    cost, order = dijkstra(graph.indptr, graph.indices, graph.data, s, g)
    path = nodes[order] if order else np.zeros((0, 2))
    return Query(path=path, cost_m=cost, graph=graph, nodes=nodes)
