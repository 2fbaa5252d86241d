"""RRT-Connect (Kuffner & LaValle 2000): two trees, from start and goal, grown towards random samples and
greedily towards each other until they meet."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dezniro.plan.grid import Checker


class _Tree:
    def __init__(self, root: NDArray[np.float64], capacity: int) -> None:
        self.points = np.zeros((capacity, 2))
        self.parent = np.full(capacity, -1, dtype=np.intp)
        self.points[0] = root
        self.n = 1

    def nearest(self, q: NDArray[np.float64]) -> int:
        d = self.points[: self.n] - q
        return int(np.argmin(np.einsum("ij,ij->i", d, d)))

    def add(self, q: NDArray[np.float64], parent: int) -> int:
        if self.n == len(self.points):  # grow by doubling
            self.points = np.vstack([self.points, np.zeros_like(self.points)])
            self.parent = np.concatenate([self.parent, np.full(len(self.parent), -1, dtype=np.intp)])
        self.points[self.n] = q
        self.parent[self.n] = parent
        self.n += 1
        return self.n - 1

    def branch(self, i: int) -> list[int]:
        out = [i]
        while self.parent[out[-1]] >= 0:
            out.append(int(self.parent[out[-1]]))
        return out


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
    capacity = 1024
    a, b = _Tree(start, capacity), _Tree(goal, capacity)
    a_is_start = True

    def extend(tree: _Tree, target: NDArray[np.float64]) -> tuple[str, int]:
        i = tree.nearest(target)
        q = tree.points[i]
        d = float(np.linalg.norm(target - q))
        new = target if d <= step_m else q + (target - q) * (step_m / d)
        if not cspace.segments_free(q[None], new[None], resolution_m)[0]:
            return "trapped", -1
        j = tree.add(new, i)
        return ("reached" if d <= step_m else "advanced"), j

    for it in range(1, max_iterations + 1):
        q_rand = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
        status, j = extend(a, q_rand)
        if status != "trapped":
            q_new = a.points[j].copy()
            while True:  # CONNECT: greedily grow the other tree towards q_new
                status_b, k = extend(b, q_new)
                if status_b != "advanced":
                    break
            if status_b == "reached":
                branch_a = a.points[a.branch(j)][::-1]
                branch_b = b.points[b.branch(k)]
                path = np.vstack([branch_a, branch_b[1:]])  # q_new appears at both ends of the join
                if not a_is_start:
                    path = path[::-1]
                trees = ((a.points[: a.n], a.parent[: a.n]), (b.points[: b.n], b.parent[: b.n]))
                return RrtResult(path=path, trees=trees if a_is_start else trees[::-1], iterations=it)
        a, b = b, a
        a_is_start = not a_is_start
    trees = ((a.points[: a.n], a.parent[: a.n]), (b.points[: b.n], b.parent[: b.n]))
    return RrtResult(path=np.zeros((0, 2)), trees=trees if a_is_start else trees[::-1], iterations=max_iterations)
