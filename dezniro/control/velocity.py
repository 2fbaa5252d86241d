"""Velocity control of one arm (the lab's tasks D–G) through its joint velocity servos.

``TwistPinv`` is the lab's law: the twist from the hand's pose to the reference's next pose, q̇₁ = J⁺ T with
the damped pseudoinverse, plus a secondary task q̇₂ in the null space, q̇ = q̇₁ + N q̇₂ (or q̇₁ + q̇₂ with the
projection switched off, to show why it is there). ``MinkVelocity`` solves the same frame task as a QP with
mink each tick. Both keep the joint limits by zeroing a joint's velocity that would push it further past
``LIMIT_MARGIN_RAD`` of its range, and scale the whole q̇ down (direction kept) when a joint would exceed its
speed limit (the servo's control range).

``CommandStream`` is the robot's command interface: when the controller stops sending (returns None, as after
Ctrl-C), the velocity servos keep the last command, as the lab saw; with a watchdog, a deadline missed by
``watchdog_s`` commands zero velocity instead, and the arm comes to rest.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.control.cartesian import PoseTrajectory, min_jerk
from dezniro.errors import ControllerFailed
from dezniro.kinematics.twist import dpinv_apply, padded, twist
from dezniro.robots.denir import ARM_JOINTS, joint_dof_indices, joint_qpos_indices

Vec = NDArray[np.float64]
LIMIT_MARGIN_RAD = 0.01
ELBOW_JOINTS = 4  # S0, S1, E0, E1 move the elbow


class ArmState:
    """One arm's indices and limits in a model, and its hand's pose and Jacobians read from MjData. With a
    ``position_noise_m`` σ the hand's position is measured as a sensor would: each reading off by a normal
    error of σ on each axis (seeded by ``seed``), the lab's remark that a velocity from finite differences of
    noisy positions amplifies the noise by 1/Δt."""

    def __init__(self, model: mujoco.MjModel, side: str, position_noise_m: float = 0.0, seed: int = 0) -> None:
        self.model = model
        self.side = side
        self.noise_m = position_noise_m
        self._rng = np.random.default_rng([seed, 7919])
        self.qadr = np.array(joint_qpos_indices(model, side))
        self.dofs = np.array(joint_dof_indices(model, side))
        self.site = model.site(f"{side}/tcp").id
        self.elbow = model.body(f"{side}/e1").id
        joints = [model.joint(f"{side}/{j}").id for j in ARM_JOINTS]
        self.lo, self.hi = model.jnt_range[joints].T.copy()
        acts = [model.actuator(f"{side}/{j}").id for j in ARM_JOINTS]
        self.speed = np.abs(model.actuator_ctrlrange[acts]).min(axis=1)
        self._inv_speed = (1.0 / self.speed).tolist()
        self.hi_margin = (self.hi - LIMIT_MARGIN_RAD).tolist()
        self.lo_margin = (self.lo + LIMIT_MARGIN_RAD).tolist()
        self._jac = np.zeros((6, model.nv))  # linear rows, then angular: mj_jac* write into the two halves
        self._jp, self._jr = self._jac[:3], self._jac[3:]
        self._quat = np.zeros(4)

    def pose(self, data: mujoco.MjData) -> tuple[Vec, Vec]:
        """The hand's (TCP site's) position [m], as measured (see the class), and orientation (w, x, y, z)."""
        mujoco.mju_mat2Quat(self._quat, data.site_xmat[self.site])
        p = data.site_xpos[self.site].copy()
        if self.noise_m > 0.0:
            p += self._rng.normal(0.0, self.noise_m, 3)
        return p, self._quat.copy()

    def hand_jacobian(self, data: mujoco.MjData) -> Vec:
        """The 6x7 TCP Jacobian (linear rows, then angular) over this arm's joints."""
        mujoco.mj_jacSite(self.model, data, self._jp, self._jr, self.site)
        return self._jac[:, self.dofs]

    def elbow_jacobian(self, data: mujoco.MjData) -> Vec:
        """The lab's elbow Jacobian: 6x4 over S0–E1, padded with zero columns to 6x7."""
        mujoco.mj_jacBody(self.model, data, self._jp, self._jr, self.elbow)
        return padded(self._jac[:, self.dofs[:ELBOW_JOINTS]], 7)

    def limit(self, qd: Vec, q: Vec) -> Vec:
        """Joint limits (no velocity past them) and speed limits (scale the whole q̇, keeping its direction)."""
        qd = qd.copy()
        for i, (qi, v) in enumerate(zip(q.tolist(), qd.tolist())):  # 7 floats: a plain loop beats numpy here
            if (qi >= self.hi_margin[i] and v > 0) or (qi <= self.lo_margin[i] and v < 0):
                qd[i] = 0.0
        scale = max(abs(v) * s for v, s in zip(qd.tolist(), self._inv_speed))
        return qd / scale if scale > 1.0 else qd


class Secondary(Protocol):
    """A null-space task: the joint velocity q̇₂ it wants."""

    def reset(self, arm: ArmState, data: mujoco.MjData) -> None: ...

    def __call__(self, arm: ArmState, data: mujoco.MjData, q: Vec) -> Vec: ...


class Posture:
    """Task G i: q̇₂ = gain (q_des − q) / Δt, towards a desired configuration."""

    def __init__(self, q_des: Vec, gain: float, dt_s: float) -> None:
        self.q_des, self.gain, self.dt = np.asarray(q_des, dtype=float), gain, dt_s

    def reset(self, arm: ArmState, data: mujoco.MjData) -> None:
        pass

    def __call__(self, arm: ArmState, data: mujoco.MjData, q: Vec) -> Vec:
        return posture_velocity(q, self.q_des, self.gain, self.dt)


def posture_velocity(q: Vec, q_des: Vec, gain: float, dt_s: float) -> Vec:
    """The lab's posture task (G i): the joint velocity q̇₂ = gain (q_des − q) / Δt towards ``q_des``."""
    return gain * (q_des - q) / dt_s


class ElbowAway:
    """Task G ii: move the elbow away from an obstacle within ``influence_m``: q̇₂ = J_elbow⁺ v_elbow, with the
    linear rows of the padded elbow Jacobian and v_elbow of ``speed_m_s`` pointing away from the obstacle.

    The speed ramps in over ``ramp_s`` (minimum jerk) from the moment the obstacle is first within reach: a
    step of q̇₂ is a step of every joint's velocity, which the servos follow with different lags, so the hand
    would move during the step (measured: 1.2 mm when a sphere appears, 6e-8 m once moving)."""

    def __init__(self, obstacle: str, speed_m_s: float, influence_m: float, eps: float, ramp_s: float = 0.5) -> None:
        self.obstacle, self.speed, self.influence, self.eps, self.ramp_s = obstacle, speed_m_s, influence_m, eps, ramp_s

    def reset(self, arm: ArmState, data: mujoco.MjData) -> None:
        self._body = arm.model.body(self.obstacle).id
        self._seen_s: float | None = None

    def __call__(self, arm: ArmState, data: mujoco.MjData, q: Vec) -> Vec:
        away = data.xpos[arm.elbow] - data.xpos[self._body]
        dist = math.sqrt(float(away @ away))
        if dist > self.influence or dist < 1e-9:
            return np.zeros(7)
        if self._seen_s is None:
            self._seen_s = data.time
        ramp, _ = min_jerk((data.time - self._seen_s) / self.ramp_s)
        j = arm.elbow_jacobian(data)[:3]
        return dpinv_apply(j, self.eps, (ramp * self.speed / dist) * away)


class TwistPinv:
    """The lab's velocity law for one arm: q̇ = J⁺ T (+ N q̇₂), T the twist to the reference ``dt_s`` ahead."""

    def __init__(self, side: str, reference: PoseTrajectory, dt_s: float, eps: float,
                 secondary: Secondary | None = None, project: bool = True, position_noise_m: float = 0.0,
                 seed: int = 0) -> None:
        self.side, self.reference, self.dt, self.eps = side, reference, dt_s, eps
        self.secondary, self.project = secondary, project
        self.noise_m, self.seed = position_noise_m, seed

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.arm = ArmState(model, self.side, self.noise_m, self.seed)
        if self.secondary is not None:
            self.secondary.reset(self.arm, data)

    def __call__(self, data: mujoco.MjData) -> Vec:
        arm = self.arm
        p_des, q_des, _ = self.reference.at(data.time + self.dt)
        p, quat = arm.pose(data)
        j = arm.hand_jacobian(data)
        t = twist(p, quat, p_des, q_des, self.dt)
        q = data.qpos[arm.qadr]
        if self.secondary is None:
            qd = dpinv_apply(j, self.eps, t)  # q̇₁ = J⁺ T
        elif self.project:
            # q̇₁ + N q̇₂ = J⁺ T + (I − J⁺ J) q̇₂ = q̇₂ + J⁺ (T − J q̇₂): the lab's projector
            # (kinematics.twist.nullspace) applied in one solve, without forming J⁺ or N every tick
            qd2 = self.secondary(arm, data, q)
            qd = qd2 + dpinv_apply(j, self.eps, t - j @ qd2)
        else:
            qd = dpinv_apply(j, self.eps, t) + self.secondary(arm, data, q)
        return arm.limit(qd, q)


class JointReference:
    """Position control of the same hand motion (the lab's figure of position beside velocity control): the
    lab's twist law integrated on the kinematic model before the run, q_ref(k+1) = q_ref(k) + Δt J⁺ T, from
    the arm's start, and each tick's q_ref sent to the arm's position servos. The loop round the hand is
    closed inside the servos, on the measured joints, not through the command channel."""

    def __init__(self, model: mujoco.MjModel, side: str, reference: PoseTrajectory, dt_s: float, eps: float,
                 q_start: Vec, control_dt_s: float, n_ticks: int) -> None:
        scratch = mujoco.MjData(model)
        scratch.qpos[:] = q_start
        arm = ArmState(model, side)  # its limits are a velocity servo's: not applied to this reference
        refs = np.empty((n_ticks + 1, len(arm.qadr)))
        for k in range(n_ticks + 1):
            scratch.time = k * control_dt_s
            mujoco.mj_kinematics(model, scratch)
            mujoco.mj_comPos(model, scratch)  # the Jacobian needs the bodies' centres
            refs[k] = scratch.qpos[arm.qadr]
            p_des, q_des, _ = reference.at(scratch.time + dt_s)
            p, quat = arm.pose(scratch)
            qd = dpinv_apply(arm.hand_jacobian(scratch), eps, twist(p, quat, p_des, q_des, dt_s))
            scratch.qpos[arm.qadr] = np.clip(scratch.qpos[arm.qadr] + control_dt_s * qd, arm.lo, arm.hi)
        self.refs, self.control_dt_s = refs, control_dt_s

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        pass

    def __call__(self, data: mujoco.MjData) -> Vec:
        k = min(round(data.time / self.control_dt_s), len(self.refs) - 1)
        return self.refs[k]


class MinkVelocity:
    """The same frame task solved by mink's differential IK each tick (a QP with the joint and speed limits as
    constraints), the joint velocities sent to this arm's servos. mink works on ``ik_model``, the world with
    only this arm's joints (``robots.denir.arm_only_model``), set to this arm's angles each tick.

    ``mink.solve_ik`` is mink's ``build_ik`` and the QP solve, after a check of the configuration's limits
    that with ``safety_break`` off only prints; the controller calls the two itself (``ArmState.limit``
    guards the limits each tick), which saves the check's ~30 µs a tick."""

    def __init__(self, side: str, reference: PoseTrajectory, dt_s: float, damping: float,
                 ik_model: mujoco.MjModel) -> None:
        self.side, self.reference, self.dt, self.damping = side, reference, dt_s, damping
        self.ik_model = ik_model

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        import mink  # the mink law's alone: the lab's law runs without it
        import qpsolvers

        self._mink, self._qpsolvers = mink, qpsolvers
        self.arm = ArmState(model, self.side)
        ik = self.ik_model
        self.cfg = mink.Configuration(ik)
        self._ik_qadr = np.array(joint_qpos_indices(ik, self.side))
        self._ik_dofs = np.array(joint_dof_indices(ik, self.side))
        self._q = ik.qpos0.copy()
        self.task = mink.FrameTask(f"{self.side}/tcp", "site", position_cost=1.0, orientation_cost=1.0)
        speeds = {f"{self.side}/{j}": float(v) for j, v in zip(ARM_JOINTS, self.arm.speed)}
        self.limits: list[Any] = [mink.ConfigurationLimit(ik), mink.VelocityLimit(ik, speeds)]

    def __call__(self, data: mujoco.MjData) -> Vec:
        mink, qpsolvers = self._mink, self._qpsolvers
        p_des, q_des, _ = self.reference.at(data.time + self.dt)
        q = data.qpos[self.arm.qadr]
        self._q[self._ik_qadr] = q
        self.cfg.update(self._q)
        self.task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3(q_des), p_des))
        problem = mink.build_ik(self.cfg, [self.task], self.dt, self.damping, self.limits)
        result = qpsolvers.solve_problem(problem, solver="daqp")
        if not result.found or result.x is None:
            raise ControllerFailed(f"mink's differential IK has no solution at t = {data.time:.3f} s "
                                   "(solver daqp)")
        return self.arm.limit(result.x[self._ik_dofs] / self.dt, q)


class StopAt:
    """A controller whose command stream stops at ``stop_s`` (the lab's Ctrl-C): it returns None from then."""

    def __init__(self, inner: TwistPinv | MinkVelocity, stop_s: float) -> None:
        self.inner, self.stop_s = inner, stop_s

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.inner.reset(model, data)

    def __call__(self, data: mujoco.MjData) -> Vec | None:
        return None if data.time + 1e-9 >= self.stop_s else self.inner(data)


class CommandStream:
    """The arm's command interface: the last command stays while none comes (velocity mode keeps moving);
    with ``watchdog_s`` set, a command older than that is replaced by zero velocity."""

    def __init__(self, inner: StopAt | TwistPinv | MinkVelocity, watchdog_s: float | None) -> None:
        self.inner, self.watchdog_s = inner, watchdog_s

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.inner.reset(model, data)
        self._last = np.zeros(len(ARM_JOINTS))
        self._last_t = data.time

    def __call__(self, data: mujoco.MjData) -> Vec:
        command = self.inner(data)
        if command is not None:
            self._last, self._last_t = np.asarray(command, dtype=float), data.time
        elif self.watchdog_s is not None and data.time - self._last_t > self.watchdog_s - 1e-9:
            self._last = np.zeros(len(ARM_JOINTS))
        return self._last
