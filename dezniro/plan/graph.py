"""Dijkstra's shortest path, written as the planning lab teaches it.

The graph is in compressed sparse row form (``indptr``, ``indices``, ``weights``), the layout scipy.sparse
uses, so the tests can check this against ``scipy.sparse.csgraph.dijkstra`` on the very same graph.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Csr:
    """A weighted directed graph of ``n`` nodes in compressed sparse row form: node i's edges are
    ``indices[indptr[i]:indptr[i + 1]]``, with ``weights`` in the same places, each row's columns ascending:
    the canonical layout ``scipy.sparse.csr_matrix`` gives the same edges (``scipy()`` hands it one)."""

    indptr: NDArray[np.intp]
    indices: NDArray[np.intp]
    weights: NDArray[np.float64]

    @classmethod
    def of(cls, n: int, rows: NDArray[np.intp], cols: NDArray[np.intp], weights: NDArray[np.float64]) -> Csr:
        """The graph of the edges rows[k] → cols[k] of ``weights[k]`` (no edge given twice)."""
        order = np.lexsort((cols, rows))
        indptr = np.zeros(n + 1, dtype=np.intp)
        np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
        return cls(indptr, np.asarray(cols, dtype=np.intp)[order], np.asarray(weights, dtype=float)[order])

    @property
    def n(self) -> int:
        return len(self.indptr) - 1

    def scipy(self) -> Any:
        """The same graph as a ``scipy.sparse.csr_matrix`` (for scipy's own searches: the tests' oracle)."""
        import scipy.sparse

        return scipy.sparse.csr_matrix((self.weights, self.indices, self.indptr), shape=(self.n, self.n))


def dijkstra(
    indptr: NDArray[np.intp], indices: NDArray[np.intp], weights: NDArray[np.float64], source: int, target: int
) -> tuple[float, list[int]]:
    """Shortest path from ``source`` to ``target``: (cost, node list), or (inf, []) if unreachable.

    The lab's algorithm: every node starts at infinite cost except the source; repeatedly settle the
    unsettled node of least cost (a binary heap with lazy deletion) and relax its edges; stop when the
    target is settled; walk the predecessors back.
    """
    cost, prev, done = _search(indptr, indices, weights, source, target)
    if not done[target]:
        return math.inf, []
    return cost[target], path_to(prev, source, target)


def shortest_tree(
    indptr: NDArray[np.intp], indices: NDArray[np.intp], weights: NDArray[np.float64], source: int
) -> tuple[list[float], list[int]]:
    """The one-to-many search the lab says its planner lacked: the same Dijkstra run until every node is
    settled, so one search answers a path to every node: each node's cost from ``source`` (inf: unreachable)
    and its predecessor (-1: none); ``path_to`` walks one back."""
    cost, prev, _ = _search(indptr, indices, weights, source, None)
    return cost, prev


def path_to(prev: list[int], source: int, target: int) -> list[int]:
    """The node list from ``source`` to ``target`` through the predecessors of a search from ``source``."""
    path = [target]
    while path[-1] != source:
        path.append(prev[path[-1]])
    return path[::-1]


def _search(indptr: NDArray[np.intp], indices: NDArray[np.intp], weights: NDArray[np.float64], source: int,
            target: int | None) -> tuple[list[float], list[int], list[bool]]:
    n = len(indptr) - 1
    ptr, nbr, w = indptr.tolist(), indices.tolist(), weights.tolist()  # plain lists: faster per element
    cost = [math.inf] * n
    prev = [-1] * n
    done = [False] * n
    cost[source] = 0.0
    heap = [(0.0, source)]
    while heap:
        c, u = heapq.heappop(heap)
        if done[u]:
            continue
        done[u] = True
        if u == target:
            break
        for k in range(ptr[u], ptr[u + 1]):
            v = nbr[k]
            nc = c + w[k]
            if nc < cost[v]:
                cost[v] = nc
                prev[v] = u
                heapq.heappush(heap, (nc, v))
    return cost, prev, done
