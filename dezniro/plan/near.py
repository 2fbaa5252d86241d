"""The points of a set within a distance of a query point, without a KD-tree.

Joining a start or a goal to a roadmap asks which of its nodes lie within ``r``: one pass over the nodes in
NumPy answers it exactly (a KD-tree, ``scipy.spatial.cKDTree.query_ball_point``, answers the same, and the
tests check it against one), and a run that only joins a query to a roadmap needs no SciPy import (0.14 s).
The roadmap's own candidate pairs (every pair within ``r``) stay with the KD-tree (``prm.candidate_pairs``):
there the point count makes a tree worth it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def within(points: NDArray[np.float64], q: NDArray[np.float64], r: float) -> NDArray[np.intp]:
    """The indices (ascending) of the ``points`` (n, 2) at most ``r`` [m] from ``q`` (``math.hypot``'s distance)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return np.flatnonzero(np.hypot(pts[:, 0] - q[0], pts[:, 1] - q[1]) <= r).astype(np.intp)
