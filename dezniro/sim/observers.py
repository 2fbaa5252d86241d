"""Observers the step loop calls every control tick: the trajectory logger (the video recorder is in video.py)."""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from dezniro.sim.model import resolve


class TrajectoryLogger:
    """Records time, qpos, qvel, ctrl, the contact count and the world pose of named sites and bodies at every control tick.

    Buffers are allocated at reset, so a tick costs a few array copies and no allocation.
    """

    def __init__(self, sites: Sequence[str] = (), bodies: Sequence[str] = ()) -> None:
        self.site_names = tuple(sites)
        self.body_names = tuple(bodies)
        self.n = 0

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, n_ticks: int) -> None:
        self._site_ids = [resolve(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in self.site_names]
        self._body_ids = [resolve(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in self.body_names]
        self.time = np.zeros(n_ticks)
        self.qpos = np.zeros((n_ticks, model.nq))
        self.qvel = np.zeros((n_ticks, model.nv))
        self.ctrl = np.zeros((n_ticks, model.nu))
        self.ncon = np.zeros(n_ticks, dtype=np.int32)
        self._site_pos = np.zeros((n_ticks, len(self._site_ids), 3))
        self._site_mat = np.zeros((n_ticks, len(self._site_ids), 9))
        self._body_pos = np.zeros((n_ticks, len(self._body_ids), 3))
        self._body_quat = np.zeros((n_ticks, len(self._body_ids), 4))
        self.n = 0

    def __call__(self, data: mujoco.MjData) -> None:
        i = self.n
        self.time[i] = data.time
        self.qpos[i] = data.qpos
        self.qvel[i] = data.qvel
        self.ctrl[i] = data.ctrl
        self.ncon[i] = data.ncon
        if self._site_ids:
            self._site_pos[i] = data.site_xpos[self._site_ids]
            self._site_mat[i] = data.site_xmat[self._site_ids]
        if self._body_ids:
            self._body_pos[i] = data.xpos[self._body_ids]
            self._body_quat[i] = data.xquat[self._body_ids]
        self.n = i + 1

    def site_pos(self, name: str) -> NDArray[np.float64]:
        """World positions [m] of a logged site, shape (n, 3)."""
        return self._site_pos[: self.n, self.site_names.index(name)]

    def body_pos(self, name: str) -> NDArray[np.float64]:
        """World positions [m] of a logged body, shape (n, 3)."""
        return self._body_pos[: self.n, self.body_names.index(name)]

    def arrays(self) -> dict[str, NDArray[np.float64]]:
        """Everything recorded, keyed as in ``trajectory.npz``; quaternions are (w, x, y, z) like MuJoCo's."""
        n = self.n
        out: dict[str, NDArray[np.float64]] = {
            "time": self.time[:n],
            "qpos": self.qpos[:n],
            "qvel": self.qvel[:n],
            "ctrl": self.ctrl[:n],
            "ncon": self.ncon[:n],
        }
        for k, name in enumerate(self.site_names):
            out[f"pos/{name}"] = self._site_pos[:n, k]
            xyzw = Rotation.from_matrix(self._site_mat[:n, k].reshape(-1, 3, 3)).as_quat()
            out[f"quat/{name}"] = np.roll(xyzw, 1, axis=1)
        for k, name in enumerate(self.body_names):
            out[f"pos/{name}"] = self._body_pos[:n, k]
            out[f"quat/{name}"] = self._body_quat[:n, k]
        return out
