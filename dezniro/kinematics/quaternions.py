"""Unit quaternions (w, x, y, z) of rotation matrices, many at once: what the trajectory logger derives for
every logged site orientation.

Written out (Shepperd's method: the largest of the trace and the diagonal picks the stable formula, then
normalised, then w ≥ 0) because SciPy's ``Rotation.from_matrix`` costs a run 0.28 s to import
(``scipy.spatial``), more than a short run's physics. It is the same arithmetic as SciPy's, operation for
operation: a test holds it to SciPy's ``as_quat(canonical=True)`` bit for bit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def from_matrices(matrices: NDArray[np.float64], canonical: bool = True) -> NDArray[np.float64]:
    """The canonical unit quaternions (w, x, y, z; w ≥ 0, and where w = 0 the first nonzero component positive)
    of rotation matrices given as (..., 3, 3) or (..., 9) rows (MuJoCo's ``xmat``); shape (N, 4). With
    ``canonical`` off, the sign Shepperd's formula gives (SciPy's ``as_quat()`` without ``canonical``)."""
    m = np.asarray(matrices, dtype=float).reshape(-1, 3, 3)
    trace = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    choice = np.argmax(np.stack([m[:, 0, 0], m[:, 1, 1], m[:, 2, 2], trace], axis=1), axis=1)
    q = np.empty((len(m), 4))  # x, y, z, w while it is built
    for case in range(4):
        k = choice == case
        a, t = m[k], trace[k]
        if case == 0:
            rows = [1 - t + 2 * a[:, 0, 0], a[:, 1, 0] + a[:, 0, 1], a[:, 2, 0] + a[:, 0, 2], a[:, 2, 1] - a[:, 1, 2]]
        elif case == 1:
            rows = [a[:, 1, 0] + a[:, 0, 1], 1 - t + 2 * a[:, 1, 1], a[:, 2, 1] + a[:, 1, 2], a[:, 0, 2] - a[:, 2, 0]]
        elif case == 2:
            rows = [a[:, 2, 0] + a[:, 0, 2], a[:, 2, 1] + a[:, 1, 2], 1 - t + 2 * a[:, 2, 2], a[:, 1, 0] - a[:, 0, 1]]
        else:
            rows = [a[:, 2, 1] - a[:, 1, 2], a[:, 0, 2] - a[:, 2, 0], a[:, 1, 0] - a[:, 0, 1], 1 + t]
        q[k] = np.stack(rows, axis=1)
    q /= np.sqrt(np.sum(q * q, axis=1))[:, None]
    x, y, z, w = q.T
    if canonical:
        flip = (w < 0) | ((w == 0) & ((x < 0) | ((x == 0) & ((y < 0) | ((y == 0) & (z < 0))))))
        q[flip] *= -1.0
    return np.roll(q, 1, axis=1)
