"""RRT-Connect (Kuffner & LaValle 2000): two trees, from start and goal, grown towards random samples and
greedily towards each other until they meet.

Written on plain floats (the trees as lists, the samples drawn in batches, one segment checked at a time):
a tree search makes one small step at a time, where numpy's per-call cost is most of the work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dezniro.plan.grid import Checker

SAMPLE_BATCH = 64  # samples drawn from the generator at once: the same stream as one draw at a time
NUMPY_NEAREST_FROM = 256  # a tree this large is searched with numpy, a smaller one in a plain loop


class _Tree:
    def __init__(self, root: NDArray[np.float64]) -> None:
        self.xs, self.ys = [float(root[0])], [float(root[1])]
        self.parent = [-1]
        self._array = np.zeros((0, 2))  # the points as an array, kept for a large tree's nearest search

    def nearest(self, x: float, y: float) -> int:
        """The first node of least squared distance to (x, y) (as ``argmin`` over the nodes in order)."""
        xs, ys = self.xs, self.ys
        if len(xs) >= NUMPY_NEAREST_FROM:
            if len(self._array) < len(xs):
                self._array = np.column_stack([xs, ys])
            rel = self._array - (x, y)
            return int(np.argmin(np.einsum("ij,ij->i", rel, rel)))
        best, best_d = 0, math.inf
        for i in range(len(xs)):
            dx, dy = xs[i] - x, ys[i] - y
            d = dx * dx + dy * dy
            if d < best_d:
                best, best_d = i, d
        return best

    def add(self, x: float, y: float, parent: int) -> int:
        self.xs.append(x)
        self.ys.append(y)
        self.parent.append(parent)
        return len(self.xs) - 1

    def branch(self, i: int) -> list[int]:
        out = [i]
        while self.parent[out[-1]] >= 0:
            out.append(self.parent[out[-1]])
        return out

    def points(self, nodes: list[int] | None = None) -> NDArray[np.float64]:
        idx = range(len(self.xs)) if nodes is None else nodes
        return np.array([[self.xs[i], self.ys[i]] for i in idx], dtype=float).reshape(-1, 2)

    def arrays(self) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
        return self.points(), np.array(self.parent, dtype=np.intp)


@dataclass(frozen=True)
class RrtResult:
    """The path [m] (empty if none), both trees' points and parents (for plots), and iterations used."""

    path: NDArray[np.float64]
    trees: tuple[tuple[NDArray[np.float64], NDArray[np.intp]], ...]
    iterations: int


def rrt_connect(
    cspace: Checker,
    start: NDArray[np.float64],
    goal: NDArray[np.float64],
    step_m: float,
    max_iterations: int,
    resolution_m: float,
    rng: np.random.Generator,
) -> RrtResult:
    """Plan from start to goal; a path is returned as soon as the trees connect."""
    x0, x1, y0, y1 = cspace.extent_m
    a, b = _Tree(start), _Tree(goal)
    a_is_start = True
    segment_free = cspace.segment_free

    def extend(tree: _Tree, tx: float, ty: float) -> tuple[str, int]:
        i = tree.nearest(tx, ty)
        qx, qy = tree.xs[i], tree.ys[i]
        dx, dy = tx - qx, ty - qy
        d = math.sqrt(dx * dx + dy * dy)
        if d <= step_m:
            nx, ny = tx, ty
        else:
            nx, ny = qx + dx * (step_m / d), qy + dy * (step_m / d)
        if not segment_free(qx, qy, nx, ny, resolution_m):
            return "trapped", -1
        return ("reached" if d <= step_m else "advanced"), tree.add(nx, ny, i)

    def trees() -> tuple[tuple[NDArray[np.float64], NDArray[np.intp]], ...]:
        pair = (a.arrays(), b.arrays())
        return pair if a_is_start else pair[::-1]

    samples: list[list[float]] = []
    for it in range(1, max_iterations + 1):
        if not samples:  # Generator.uniform draws its doubles in order: a batch is the scalar draws' stream
            samples = rng.uniform((x0, y0), (x1, y1), size=(SAMPLE_BATCH, 2)).tolist()[::-1]
        rx, ry = samples.pop()
        status, j = extend(a, rx, ry)
        if status != "trapped":
            qx, qy = a.xs[j], a.ys[j]
            while True:  # CONNECT: greedily grow the other tree towards q_new
                status_b, k = extend(b, qx, qy)
                if status_b != "advanced":
                    break
            if status_b == "reached":
                branch_a = a.points(a.branch(j))[::-1]
                branch_b = b.points(b.branch(k))
                path = np.vstack([branch_a, branch_b[1:]])  # q_new appears at both ends of the join
                if not a_is_start:
                    path = path[::-1]
                return RrtResult(path=path, trees=trees(), iterations=it)
        a, b = b, a
        a_is_start = not a_is_start
    return RrtResult(path=np.zeros((0, 2)), trees=trees(), iterations=max_iterations)
