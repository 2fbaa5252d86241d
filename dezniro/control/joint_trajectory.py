"""Track a precomputed joint reference with a joint PID, optionally plus model-based feedforward."""

from __future__ import annotations

from typing import Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.control.pid import JointPid, PidGains

Feedforward = Literal["none", "bias", "computed-torque"]


class JointTrajectoryController:
    """PID on each joint around a reference sampled at every control tick.

    Feedforward (the model lab's "future work"):
      - ``"bias"``: add MuJoCo's ``qfrc_bias`` (gravity plus Coriolis/centrifugal at the measured state).
      - ``"computed-torque"``: add ``M(q) q̈_ref + qfrc_bias``, MuJoCo's inverse dynamics of the reference
        acceleration at the measured state (joint armature included in M).

    The step loop calls ``mj_step1`` before every tick, so ``qfrc_bias`` and ``qM`` are those of the
    current state; this controller only reads them.
    """

    def __init__(
        self,
        q_ref: NDArray[np.float64],
        qd_ref: NDArray[np.float64],
        qdd_ref: NDArray[np.float64],
        gains: PidGains,
        control_dt_s: float,
        feedforward: Feedforward = "none",
    ) -> None:
        # Python lists: indexing a list of floats per tick is several times cheaper than numpy rows.
        self._q_ref = q_ref.tolist()
        self._qd_ref = qd_ref.tolist()
        self._qdd_ref = qdd_ref
        self._gains = gains
        self._dt = control_dt_s
        self._inv_dt = 1.0 / control_dt_s
        self._last = len(self._q_ref) - 1
        self.feedforward = feedforward

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        if model.nu != model.nv or not np.all(model.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT):
            raise ValueError("JointTrajectoryController expects one joint motor per degree of freedom")
        limits = np.where(
            model.actuator_ctrllimited, np.abs(model.actuator_ctrlrange).min(axis=1), np.inf
        ).tolist()
        self.pid = JointPid(self._gains, limits, self._dt)
        self._model = model
        self._qpos = data.qpos
        self._qvel = data.qvel
        self._bias = data.qfrc_bias
        self._mulm_out = np.zeros(model.nv)
        self._ff = np.zeros(model.nv)

    def __call__(self, data: mujoco.MjData) -> list[float]:
        k = int(data.time * self._inv_dt + 0.5)
        if k > self._last:
            k = self._last
        tau_ff = None
        if self.feedforward == "bias":
            tau_ff = self._bias.tolist()
        elif self.feedforward == "computed-torque":
            mujoco.mj_mulM(self._model, data, self._mulm_out, self._qdd_ref[k])
            tau_ff = np.add(self._mulm_out, self._bias, out=self._ff).tolist()
        return self.pid(self._qpos.tolist(), self._qvel.tolist(), self._q_ref[k], self._qd_ref[k], tau_ff)
