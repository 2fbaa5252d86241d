"""Torque control of one arm (the lab's tasks H–I) through its torque motors.

``TorqueArm`` plays three stages in time:

1. **Servo**: the arm follows its step timeline (``control.sequence``: the pick, the pull-back) as position
   control built on the motors: τ = b(q, q̇) + M(q) q̈_ref + Kp (q_ref − q) + Kd (q̇_ref − q̇), with the
   position servos' gains; b is MuJoCo's bias force (gravity, Coriolis) when ``compensate`` is on.
2. **Force**: the lab's Cartesian law, τ = Jᵀ [F; M] (+ b when compensating) − D q̇ with
   F = F_phase + Kp ⊙ (p_ref − p) − Kd ⊙ v and M = Kp_rot ⊙ r θ − Kd_rot ⊙ ω (r θ the rotation from the hand's
   orientation to the one it had when the force stage began; v, ω = J q̇). Phases run one after another,
   each until the hand passes its ``stop_y_m`` moving the way its force pushes, or ``max_s`` has passed; the
   list repeats ``cycles`` times (the wipe's strokes). A phase with ``release`` opens the gripper as it ends
   (the throw's y_stop); the arm then follows through for ``follow_s`` with the PD alone (no phase force),
   so the hand does not brake while the fingers are still opening round the brick.
3. **Hold**: after the last phase the servo holds the joints where they were then (brakes the arm).

The angular terms hold the hand's commanded orientation at the force stage's start (``ForceStage.
reference_quat``: the step timeline's reference there, by forward kinematics), known before the run.

Two implementations of one law (``[force] law``): ``TorqueArm`` computes it in Python every control tick and
commands joint torques clipped to the motors' ranges (``law = "python"``, the reference, and what a controller
of the user's subclasses); ``NativeTorqueArm`` has MuJoCo compute it every physics step, in C, through the
actuators ``dezniro.robots.actuators.add_torque_law`` adds (``law = "mujoco"``): Python only switches the
stage's terms on and off, sets the feed-forward (the reference's inertia and PD terms, the Coriolis forces)
and the phase's force at the control rate, and checks the phases' stops. From the same state both give the
same joint torques (a test holds them to 1e-9 N·m, clamped or not); the native law holds its stiff terms
between control ticks, so it may decide less often than every physics step.
The gripper is driven by ``TorqueGripper``, which reads the arm's release flag.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.control.sequence import FINGER_OPEN_M, GripperSequence, Timeline
from dezniro.kinematics.twist import rotation_vector
from dezniro.robots.actuators import LAW_CART, LAW_DAMP, LAW_PD, LAW_PUSH, POSITION_KP, POSITION_KV
from dezniro.robots.denir import ARM_JOINTS, joint_dof_indices, joint_qpos_indices

Vec = NDArray[np.float64]
Vec3 = tuple[float, float, float]
MAX_FORCE_N = 200.0  # no key asks the hand for more: Baxter's arm lifts a few kilograms
Law = Literal["mujoco", "python"]


@dataclass(frozen=True)
class ForcePhase:
    """One phase of the force stage: a constant hand force [N], the PD reference point, when it ends."""

    force_n: Vec3 = field(metadata={"min": -MAX_FORCE_N, "max": MAX_FORCE_N, "unit": "N"})
    stop_y_m: float | None = field(default=None, metadata={"min": -1.5, "max": 1.5, "unit": "m"})
    max_s: float = field(default=10.0, metadata={"gt": 0.0, "max": 120.0, "unit": "s"})
    ref_m: Vec3 | None = field(default=None, metadata={"min": -2.0, "max": 3.0, "unit": "m"})  # None: where it starts
    release: bool = False

    def check(self) -> tuple[str, str] | None:
        """A phase that ends at a y needs a force along y to get there."""
        if self.stop_y_m is not None and self.force_n[1] == 0.0:
            return "stop_y_m", "a phase that stops at a y needs force_n[1] != 0 to push the hand there"
        return None


@dataclass(frozen=True)
class ForceGains:
    """The Cartesian PD and the joint damping of the force stage. The lab's wipe: kp (400, 0, 0) N/m about
    x = 0.75 m; kd 20 (1, 0.2, 1) N·s/m; kd_rot (120, 0, 0) N·m·s/rad (its −6 ω_x term); no orientation
    stiffness. ``kp_rot`` and ``joint_kd`` are beyond the lab (0 gives the lab's law exactly)."""

    kp_n_m: Vec3 = field(default=(0.0, 0.0, 0.0), metadata={"min": 0.0, "max": 5000.0, "unit": "N/m"})
    kd_n_s_m: Vec3 = field(default=(0.0, 0.0, 0.0), metadata={"min": 0.0, "max": 500.0, "unit": "N·s/m"})
    kp_rot_nm_rad: Vec3 = field(default=(0.0, 0.0, 0.0), metadata={"min": 0.0, "max": 500.0, "unit": "N·m/rad"})
    kd_rot_nm_s_rad: Vec3 = field(default=(0.0, 0.0, 0.0), metadata={"min": 0.0, "max": 500.0, "unit": "N·m·s/rad"})
    joint_kd: float = field(default=0.0, metadata={"min": 0.0, "max": 50.0, "unit": "N·m·s/rad"})


@dataclass(frozen=True)
class ForceStage:
    """What the force stage asks, as a torque task hands it to a controller of the user's: when it starts [s],
    its phases (each a force [N], a reference point [m] or None for where the phase starts, and its stop: past
    ``stop_y_m`` or after ``max_s``; ``release`` opens the gripper), how many times they repeat, the gains, whether
    gravity is compensated, the follow-through after a release [s], and the orientation (w, x, y, z) the
    angular terms hold (None: the hand's own when the stage starts)."""

    start_s: float
    phases: tuple[ForcePhase, ...]
    cycles: int
    gains: ForceGains
    compensate: bool
    follow_s: float
    reference_quat: tuple[float, float, float, float] | None = None


class TorqueArm:
    """One arm through its torque motors: servo along ``reference`` (the step timeline's joint reference, a
    function of time: ``ArmSequence.reference``) until the force stage starts, its phases, hold.

    ``joint_torque`` is the lab's τ = Jᵀ [F; M]: a subclass may give its own (the torque exercise does)."""

    def __init__(self, side: str, reference: Callable[[float], tuple[Vec, Vec, Vec]], stage: ForceStage) -> None:
        self.side, self.reference = side, reference
        self.force_s, self.phases, self.cycles = stage.start_s, stage.phases, stage.cycles
        self.follow_s = stage.follow_s
        self.gains, self.compensate = stage.gains, stage.compensate
        self.reference_quat = stage.reference_quat
        self.kp = np.array([POSITION_KP[j] for j in ARM_JOINTS])
        self.kd = np.array([POSITION_KV[j] for j in ARM_JOINTS])
        self.released = False  # read by the gripper, which may run while another controller drives the arm

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model = model
        # the arm's joints are one chain: its qpos and dof addresses run on, so slices (views) pick them out
        self.qadr = contiguous(joint_qpos_indices(model, self.side))
        self.dofs = contiguous(joint_dof_indices(model, self.side))
        self.site = model.site(f"{self.side}/tcp").id
        acts = [model.actuator(f"{self.side}/{j}").id for j in ARM_JOINTS]
        self.lo, self.hi = model.actuator_ctrlrange[acts].T.copy()
        self._jac = np.zeros((6, model.nv))
        self._jp, self._jr = self._jac[:3], self._jac[3:]  # mj_jacSite writes into the two halves
        self._qacc = np.zeros(model.nv)
        self._tau = np.zeros(model.nv)
        self._quat = np.zeros(4)
        self.stage = "servo"
        self.k = 0  # the phase index over all cycles
        self.released = False
        self.released_s: float | None = None
        self.phase_started_s = 0.0
        self._q_hold: Vec | None = None
        self._ref: Vec | None = None
        self._quat_ref: Vec | None = None
        g = self.gains  # as tuples of floats once, not per tick
        self._kp_lin, self._kd_lin = tuple(map(float, g.kp_n_m)), tuple(map(float, g.kd_n_s_m))
        self._kp_rot, self._kd_rot = tuple(map(float, g.kp_rot_nm_rad)), tuple(map(float, g.kd_rot_nm_s_rad))
        self._forces = [tuple(map(float, ph.force_n)) for ph in self.phases]
        self._ref_list = (0.0, 0.0, 0.0)
        self._wrench = np.zeros(6)
        self._zero = np.zeros(len(ARM_JOINTS))

    def _bias(self, data: mujoco.MjData) -> Vec:
        return data.qfrc_bias[self.dofs] if self.compensate else self._zero

    def _clip(self, tau: Vec) -> Vec:
        return np.minimum(np.maximum(tau, self.lo), self.hi)  # the motors' ranges

    def _servo(self, data: mujoco.MjData, q_ref: Vec, qd_ref: Vec, qdd_ref: Vec) -> Vec:
        self._qacc[:] = 0.0
        self._qacc[self.dofs] = qdd_ref
        mujoco.mj_mulM(self.model, data, self._tau, self._qacc)
        q, qd = data.qpos[self.qadr], data.qvel[self.dofs]
        return self._bias(data) + self._tau[self.dofs] + self.kp * (q_ref - q) + self.kd * (qd_ref - qd)

    def _phase(self) -> ForcePhase:
        return self.phases[self.k % len(self.phases)]

    def _start_phase(self, data: mujoco.MjData, p: Vec) -> None:
        self.phase_started_s = data.time
        ref = self._phase().ref_m
        self._ref = p.copy() if ref is None else np.asarray(ref, dtype=float)
        self._ref_list = tuple(self._ref.tolist())

    def _phase_over(self, data: mujoco.MjData, p: Vec) -> bool:
        phase = self._phase()
        if data.time - self.phase_started_s >= phase.max_s - 1e-9:
            return True
        if phase.stop_y_m is None:
            return False
        return (p[1] <= phase.stop_y_m) if phase.force_n[1] < 0 else (p[1] >= phase.stop_y_m)

    def __call__(self, data: mujoco.MjData) -> Vec:
        if self.stage == "servo":
            if data.time + 1e-9 < self.force_s:
                q, qd, qdd = self.reference(data.time)
                return self.servo_command(data, q, qd, qdd)
            self.stage = "force"
            if self.reference_quat is not None:
                self._quat_ref = np.array(self.reference_quat, dtype=float)
            else:
                mujoco.mju_mat2Quat(self._quat, data.site_xmat[self.site])
                self._quat_ref = self._quat.copy()
            self._start_phase(data, data.site_xpos[self.site])
        if self.stage == "force":
            p = data.site_xpos[self.site]
            while self._phase_over(data, p):
                if self._phase().release and not self.released:
                    self.released, self.released_s = True, data.time
                    self.stage = "follow"
                    break
                self.k += 1
                if self.k >= self.cycles * len(self.phases):
                    self.stage = "hold"
                    self._q_hold = data.qpos[self.qadr].copy()
                    break
                self._start_phase(data, p)
            else:
                return self.force_command(data, p)
        if self.stage == "follow":  # after a release: no phase force, the PD alone, while the fingers open
            assert self.released_s is not None
            if data.time - self.released_s < self.follow_s - 1e-9:
                return self.force_command(data, data.site_xpos[self.site], push=False)
            self.stage = "hold"
            self._q_hold = data.qpos[self.qadr].copy()
        assert self._q_hold is not None
        return self.servo_command(data, self._q_hold, self._zero, self._zero)

    def servo_command(self, data: mujoco.MjData, q_ref: Vec, qd_ref: Vec, qdd_ref: Vec) -> Vec:
        """The command that servoes the joints to the reference (the law's stage 1, and the hold)."""
        return self._clip(self._servo(data, q_ref, qd_ref, qdd_ref))

    def force_command(self, data: mujoco.MjData, p: Vec, push: bool = True) -> Vec:
        """The command of the force stage at hand position ``p`` (``push``: with the phase's force)."""
        return self._clip(self._force(data, p, push))

    def _force(self, data: mujoco.MjData, p: Vec, push: bool = True) -> Vec:
        """The lab's τ = Jᵀ [F; M] with the Cartesian PD, plus bias and joint damping. The wrench's six numbers
        are plain floats (numpy's cost is per call, not per number)."""
        mujoco.mj_jacSite(self.model, data, self._jp, self._jr, self.site)
        j = self._jac[:, self.dofs].copy()  # C-ordered, as the products below expect
        qd = data.qvel[self.dofs]
        vx, vy, vz, wx, wy, wz = (j @ qd).tolist()
        mujoco.mju_mat2Quat(self._quat, data.site_xmat[self.site])
        assert self._ref is not None and self._quat_ref is not None
        rx, ry, rz = rotation_vector(self._quat, self._quat_ref)  # r θ from the hand to its reference orientation
        (px, py, pz), (ax, ay, az) = p.tolist(), self._ref_list
        (kx, ky, kz), (dx, dy, dz) = self._kp_lin, self._kd_lin
        (kax, kay, kaz), (dax, day, daz) = self._kp_rot, self._kd_rot
        fx, fy, fz = self._forces[self.k % len(self.phases)] if push else (0.0, 0.0, 0.0)
        self._wrench[:] = (kx * (ax - px) - dx * vx + fx, ky * (ay - py) - dy * vy + fy, kz * (az - pz) - dz * vz + fz,
                           kax * rx - dax * wx, kay * ry - day * wy, kaz * rz - daz * wz)
        return self.joint_torque(j, self._wrench) + self._bias(data) - self.gains.joint_kd * qd

    def joint_torque(self, jacobian: Vec, wrench: Vec) -> Vec:
        """The joint torques for the hand's wrench (``joint_torque``, the module's function)."""
        return joint_torque(jacobian, wrench)


class NativeTorqueArm(TorqueArm):
    """The same law run by MuJoCo (``law = "mujoco"``): the arm's group is its seven motors (their command,
    the feed-forward torque [N·m]) and the law's actuators (``add_torque_law``; ``LAW_ACTUATORS`` in order:
    the joint PD's and the joint damping's switches, the Cartesian PD's switches, the hand's force [N])."""

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        super().reset(model, data)
        n = len(ARM_JOINTS)
        self._out = np.zeros(n + len(LAW_PD) + len(LAW_DAMP) + len(LAW_CART) + len(LAW_PUSH))
        self._ff = slice(0, n)
        self._pd = slice(n, n + len(LAW_PD))
        self._damp = slice(self._pd.stop, self._pd.stop + len(LAW_DAMP))
        self._cart = slice(self._damp.stop, self._damp.stop + len(LAW_CART))
        self._push = slice(self._cart.stop, self._cart.stop + len(LAW_PUSH))
        self._kp_ref = np.array(self._kp_lin)  # the PD's reference term kp · x_ref goes with the phase's force

    def _coriolis(self, data: mujoco.MjData) -> Vec:
        """What MuJoCo's gravity compensation leaves of the bias forces (Coriolis, the fingers' weight)."""
        if not self.compensate:
            return self._zero
        return data.qfrc_bias[self.dofs] - data.qfrc_gravcomp[self.dofs]

    def servo_command(self, data: mujoco.MjData, q_ref: Vec, qd_ref: Vec, qdd_ref: Vec) -> Vec:
        self._qacc[:] = 0.0
        self._qacc[self.dofs] = qdd_ref
        mujoco.mj_mulM(self.model, data, self._tau, self._qacc)
        out = self._out
        out[self._ff] = self._coriolis(data) + self._tau[self.dofs] + self.kp * q_ref + self.kd * qd_ref
        out[self._pd] = 1.0  # with the feed-forward: kp (q_ref − q) + kv (q̇_ref − q̇), in MuJoCo every step
        out[self._damp] = out[self._cart] = out[self._push] = 0.0
        return out

    def force_command(self, data: mujoco.MjData, p: Vec, push: bool = True) -> Vec:
        assert self._ref is not None
        out = self._out
        out[self._ff] = self._coriolis(data)
        out[self._pd] = 0.0
        out[self._damp] = out[self._cart] = 1.0
        force = self._forces[self.k % len(self.phases)] if push else (0.0, 0.0, 0.0)
        out[self._push] = np.asarray(force) + self._kp_ref * self._ref  # the reference frame is at the origin
        return out


def joint_torque(jacobian: Vec, wrench: Vec) -> Vec:
    """The joint torques that make the hand exert ``wrench`` ([F; M], 6) through the hand's 6xN Jacobian
    (linear rows, then angular): the lab's τ = Jᵀ [F; M]."""
    return jacobian.T @ wrench


def contiguous(indices: list[int]) -> slice | NDArray[np.intp]:
    """A run of consecutive indices as a slice (indexing with it is a view, no copy); others as an array."""
    if indices == list(range(indices[0], indices[0] + len(indices))):
        return slice(indices[0], indices[0] + len(indices))
    return np.array(indices, dtype=np.intp)


class TorqueGripper:
    """A gripper that plays its step timeline (``GripperSequence``), then opens when its arm's force phase
    releases."""

    def __init__(self, timeline: Timeline, arm: TorqueArm) -> None:
        self.sequence, self.arm = GripperSequence(timeline), arm

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.sequence.reset(model, data)

    def __call__(self, data: mujoco.MjData) -> Vec:
        out = self.sequence(data)
        if self.arm.released:
            out[:] = FINGER_OPEN_M
        return out
