"""Potential-field planning, as the planning lab writes it.

Force at x: attraction towards the goal plus repulsion from the C-space obstacle pixels within
``influence_m``::

    F(x) = K_att · (g − x)/|g − x|  −  K_rep · (1/N) Σ_i x̂_i / d_i^p        (attraction "constant")
    F(x) = K_att · (g − x)/|g − x|² −  K_rep · (1/N) Σ_i x̂_i / d_i^p        (attraction "inverse-square")

with x̂_i the unit vector from x to obstacle pixel i, d_i its distance, N the number of those pixels, and
p = 1 (the lab's linear variant) or p = 2 (quadratic). The constant attraction is the lab sheet's; the
lab's code divides the vector to the goal by its squared length (``inverse-square``: an attraction of
magnitude K_att/|g − x|, weak far from the goal and strong near it). The robot steps ``step_m`` along F each iteration.
It stops at the goal, on a collision, at the step limit, or when it stalls: it moved less than
``stall_distance_m`` over the last ``stall_window`` steps (a local minimum, where F ≈ 0 or oscillates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from dezniro.plan.grid import OccupancyMap

Variant = Literal["linear", "quadratic"]
Attraction = Literal["constant", "inverse-square"]
Outcome = Literal["goal", "stalled", "collision", "step_limit"]


@dataclass(frozen=True)
class FieldParams:
    """Gains and limits of the field (see the module docstring)."""

    k_att: float
    k_rep: float
    variant: Variant
    step_m: float
    max_steps: int
    influence_m: float
    goal_tolerance_m: float
    stall_window: int
    stall_distance_m: float
    attraction: Attraction = "constant"


class PotentialField:
    """The force field of one C-space and goal; evaluate it anywhere, or descend it from a start."""

    def __init__(self, cspace: OccupancyMap, goal: NDArray[np.float64], params: FieldParams) -> None:
        self.cspace = cspace
        self.goal = np.asarray(goal, dtype=float)
        self.params = params
        # The obstacle pixels within influence_m of a point lie in a square of cells around its own: looked up
        # there (the occupied cells of that window, then the exact distance test), not in a KD-tree of all
        # pixels: the same pixels (a test checks it against scipy's cKDTree), at a seventh of the cost.
        self._reach = int(math.ceil(params.influence_m / cspace.resolution_m)) + 1

    def neighbours(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Vectors [m] from ``x`` to the centre of every C-space obstacle pixel within ``influence_m``."""
        grid, r = self.cspace, self._reach
        res, (x0, y0) = grid.resolution_m, grid.origin_m
        ix, iy = math.floor((x[0] - x0) / res), math.floor((x[1] - y0) / res)
        ny, nx = grid.occupied.shape
        ax, ay = max(ix - r, 0), max(iy - r, 0)
        cy, cx = np.nonzero(grid.occupied[ay : min(iy + r + 1, ny), ax : min(ix + r + 1, nx)])
        rel = np.empty((len(cx), 2))
        rel[:, 0] = x0 + (cx + ax + 0.5) * res - x[0]  # cell_centres' arithmetic, minus x
        rel[:, 1] = y0 + (cy + ay + 0.5) * res - x[1]
        return rel[np.einsum("ij,ij->i", rel, rel) <= self.params.influence_m**2]

    def force(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """F(x), the attraction plus the repulsion."""
        p = self.params
        to_goal = self.goal - x
        dist_goal = math.hypot(to_goal[0], to_goal[1])
        scale = dist_goal if p.attraction == "constant" else dist_goal * dist_goal
        attraction = p.k_att * to_goal / scale if dist_goal > 0 else np.zeros(2)
        rel = self.neighbours(x)
        if not len(rel):
            return attraction
        d = np.sqrt(np.maximum(np.einsum("ij,ij->i", rel, rel), 1e-18))
        power = 1 if p.variant == "linear" else 2
        repulsion = (d ** -(power + 1)) @ rel / len(rel)  # Σ x̂_i / d_i^p = Σ rel_i / d_i^(p+1)
        return attraction - p.k_rep * repulsion

    def descend(self, start: NDArray[np.float64]) -> tuple[NDArray[np.float64], Outcome]:
        """The trajectory from ``start`` and why it ended."""
        p = self.params
        x = np.asarray(start, dtype=float)
        points = [x]
        gx, gy = float(self.goal[0]), float(self.goal[1])
        for k in range(p.max_steps):
            if math.hypot(gx - x[0], gy - x[1]) <= p.goal_tolerance_m:
                return np.array(points), "goal"
            f = self.force(x)
            norm = math.hypot(f[0], f[1])
            if norm < 1e-12:
                return np.array(points), "stalled"
            x = x + p.step_m * f / norm
            points.append(x)
            if self.cspace.occupied_at(float(x[0]), float(x[1])):
                return np.array(points), "collision"
            if k >= p.stall_window:
                back = points[-1 - p.stall_window]
                if math.hypot(x[0] - back[0], x[1] - back[1]) < p.stall_distance_m:
                    return np.array(points), "stalled"
        return np.array(points), "step_limit"
