"""Potential-field planning, as the planning lab writes it.

Force at x: constant-magnitude attraction towards the goal plus repulsion from the C-space obstacle pixels
within ``influence_m``::

    F(x) = K_att · (g − x)/|g − x|  −  K_rep · (1/N) Σ_i x̂_i / d_i^p

with x̂_i the unit vector from x to obstacle pixel i, d_i its distance, N the number of those pixels, and
p = 1 (the lab's linear variant) or p = 2 (quadratic). The robot steps ``step_m`` along F each iteration.
It stops at the goal, on a collision, at the step limit, or when it stalls: it moved less than
``stall_distance_m`` over the last ``stall_window`` steps (a local minimum, where F ≈ 0 or oscillates).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from dezniro.plan.grid import OccupancyMap

Variant = Literal["linear", "quadratic"]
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


class PotentialField:
    """The force field of one C-space and goal; evaluate it anywhere, or descend it from a start."""

    def __init__(self, cspace: OccupancyMap, goal: NDArray[np.float64], params: FieldParams) -> None:
        iy, ix = np.nonzero(cspace.occupied)
        self._obstacles = cspace.cell_centres(ix, iy)
        self._tree = cKDTree(self._obstacles)
        self.cspace = cspace
        self.goal = np.asarray(goal, dtype=float)
        self.params = params

    def force(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """F(x), the attraction plus the repulsion."""
        p = self.params
        to_goal = self.goal - x
        dist_goal = float(np.linalg.norm(to_goal))
        attraction = p.k_att * to_goal / dist_goal if dist_goal > 0 else np.zeros(2)
        near = self._tree.query_ball_point(x, p.influence_m)
        if not near:
            return attraction
        rel = self._obstacles[near] - x
        d = np.maximum(np.linalg.norm(rel, axis=1), 1e-9)
        power = 1 if p.variant == "linear" else 2
        repulsion = (rel / d[:, None] / d[:, None] ** power).sum(axis=0) / len(near)
        return attraction - p.k_rep * repulsion

    def descend(self, start: NDArray[np.float64]) -> tuple[NDArray[np.float64], Outcome]:
        """The trajectory from ``start`` and why it ended."""
        p = self.params
        x = np.asarray(start, dtype=float)
        points = [x]
        for k in range(p.max_steps):
            if np.linalg.norm(self.goal - x) <= p.goal_tolerance_m:
                return np.array(points), "goal"
            f = self.force(x)
            norm = float(np.linalg.norm(f))
            if norm < 1e-12:
                return np.array(points), "stalled"
            x = x + p.step_m * f / norm
            points.append(x)
            if self.cspace.is_occupied(x[None])[0]:
                return np.array(points), "collision"
            if k >= p.stall_window and np.linalg.norm(x - points[-1 - p.stall_window]) < p.stall_distance_m:
                return np.array(points), "stalled"
        return np.array(points), "step_limit"
