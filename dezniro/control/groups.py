"""Controllers per actuator group: each group's controller returns only its group's command.

A robot's actuators come in named groups (``base``, ``left_arm``, ``right_arm``, ``left_gripper``,
``right_gripper``; the 3-link arm's ``arm``). A scenario names the controller of each group; a group without
one holds where it started (``Hold``). ``GroupedController`` routes every group's command into ``ctrl``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.errors import ScenarioError
from dezniro.names import resolve
from dezniro.sim.loop import Controller

Groups = Mapping[str, tuple[str, ...]]

# A velocity servo holding a joint commands v = (q_hold - q) / HOLD_VELOCITY_TIME_S.
HOLD_VELOCITY_TIME_S = 0.1
# A torque motor holding a joint: gravity and Coriolis compensation (qfrc_bias) plus PD reaching the motor's
# limit at HOLD_FULL_TORQUE_RAD of error, critically damped on the joint's own inertia.
HOLD_FULL_TORQUE_RAD = 0.05


def actuator_kind(model: mujoco.MjModel, actuator: int) -> str:
    """``position`` (a servo on the joint angle), ``velocity`` (on its rate) or ``motor`` (a torque)."""
    bias = int(model.actuator_biastype[actuator])
    if bias == mujoco.mjtBias.mjBIAS_NONE:
        return "motor"
    if bias == mujoco.mjtBias.mjBIAS_AFFINE and model.actuator_biasprm[actuator][1] != 0.0:
        return "position"
    if bias == mujoco.mjtBias.mjBIAS_AFFINE:
        return "velocity"
    raise ValueError(f"actuator {actuator}: no hold law for bias type {bias}")


class Hold:
    """Holds a group's joints where they were at reset, whatever its actuators are.

    Position servos get the reset angle as their target; velocity servos a rate that closes the error in
    ``HOLD_VELOCITY_TIME_S``; torque motors MuJoCo's bias force (gravity, Coriolis) plus a PD law.
    """

    def __init__(self, actuators: Sequence[str]) -> None:
        self.actuators = tuple(actuators)

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        ids = [resolve(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in self.actuators]
        for a in ids:
            if model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT:
                raise ValueError(f"Hold: actuator {self.actuators[ids.index(a)]} does not drive a joint")
        joints = [int(model.actuator_trnid[a][0]) for a in ids]
        self._qadr = np.array([model.jnt_qposadr[j] for j in joints])
        self._dadr = np.array([model.jnt_dofadr[j] for j in joints])
        self._kinds = [actuator_kind(model, a) for a in ids]
        self._gear = np.array([model.actuator_gear[a][0] for a in ids])
        self._hold = data.qpos[self._qadr].copy()
        force = np.array([abs(model.actuator_forcerange[a]).min() if model.actuator_forcelimited[a] else 100.0
                          for a in ids])
        self._kp = force / HOLD_FULL_TORQUE_RAD
        full = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, full)
        inertia = np.array([full[d, d] for d in self._dadr])
        self._kd = 2.0 * np.sqrt(self._kp * inertia)
        self._data_qpos, self._data_qvel, self._bias = data.qpos, data.qvel, data.qfrc_bias
        kinds = np.array(self._kinds)
        self._pos, self._vel, self._mot = (kinds == "position"), (kinds == "velocity"), (kinds == "motor")
        self._any_vel, self._any_mot = bool(self._vel.any()), bool(self._mot.any())
        self._out = np.zeros(len(ids))
        self._out[self._pos] = self._hold[self._pos]  # a position servo's target never changes
        self.constant = not (self._any_vel or self._any_mot)  # then the command is the same every tick

    def __call__(self, data: mujoco.MjData) -> NDArray[np.float64]:
        # Element by element the same arithmetic as per joint, as whole-vector operations (the hot path).
        out = self._out
        if self._any_vel:
            err = self._hold - self._data_qpos[self._qadr]
            out[self._vel] = err[self._vel] / HOLD_VELOCITY_TIME_S
        if self._any_mot:
            err = self._hold - self._data_qpos[self._qadr]
            tau = self._bias[self._dadr] + self._kp * err - self._kd * self._data_qvel[self._dadr]
            out[self._mot] = (tau / self._gear)[self._mot]
        return out


class GroupedController:
    """Calls each group's controller and writes its command into that group's actuators (a controller whose
    ``constant`` is true after its reset, as a hold on position servos, is asked once, at the reset)."""

    def __init__(self, groups: Groups, controllers: Mapping[str, Controller]) -> None:
        unknown = sorted(set(controllers) - set(groups))
        if unknown:
            raise ScenarioError(f"no actuator group named '{unknown[0]}'; valid: {', '.join(groups)}")
        self.groups = dict(groups)
        self.controllers = {name: controllers.get(name) or Hold(acts) for name, acts in groups.items()}

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self._routes = []
        self._out = np.zeros(model.nu)
        for name, acts in self.groups.items():
            ids = np.array([resolve(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in acts], dtype=np.intp)
            controller = self.controllers[name]
            controller.reset(model, data)
            if getattr(controller, "constant", False):  # a hold on position servos: written once, here
                self._out[ids] = controller(data)
            else:
                self._routes.append((ids, controller))

    def __call__(self, data: mujoco.MjData) -> NDArray[np.float64]:
        out = self._out
        for ids, controller in self._routes:
            out[ids] = controller(data)
        return out
