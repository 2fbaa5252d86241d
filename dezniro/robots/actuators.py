"""The arms' actuator sets, chosen by the scenario (like Menagerie's ``*_actuators.xml`` variants, in code).

Every set drives the seven arm joints and gives each gripper finger a position servo. Numbers and their
sources are in assets/denir/README.md.

- ``position``: joint position servos, kp 2000 N·m/rad and kv 100 N·m·s/rad (S0–E1), kp 500 and kv 20 (W0–W2),
  forces limited to Baxter's peak torques. Gravity: compensated by MuJoCo (bodies ``gravcomp = 1``, joints
  ``actuatorgravcomp``), counted in the actuator force, as Baxter's own gravity model adds it to its commands.
- ``velocity``: joint velocity servos, kv 100 (S0–E1) and 20 (W0–W2) N·m·s/rad, commands within Baxter's joint
  speed limits, forces within the peak torques; gravity compensated as for ``position``.
- ``torque``: torque motors at Baxter's peak torques (50 N·m S0–E1, 15 N·m W0–W2). Gravity: not compensated by
  the model (``gravcomp = 0``); the controller supplies it (MuJoCo's ``qfrc_bias``) or the scenario scales
  gravity, as the lab did.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import mujoco
import numpy as np

ArmActuation = Literal["position", "velocity", "torque"]
ACTUATIONS: tuple[ArmActuation, ...] = ("position", "velocity", "torque")

SHOULDER_ELBOW = ("s0", "s1", "e0", "e1")
WRIST = ("w0", "w1", "w2")
PEAK_TORQUE_NM = {**dict.fromkeys(SHOULDER_ELBOW, 50.0), **dict.fromkeys(WRIST, 15.0)}  # Baxter's specification
MAX_SPEED_RAD_S = {**dict.fromkeys(SHOULDER_ELBOW, 2.0), **dict.fromkeys(WRIST, 4.0)}  # Baxter's specification
POSITION_KP = {**dict.fromkeys(SHOULDER_ELBOW, 2000.0), **dict.fromkeys(WRIST, 500.0)}  # [N·m/rad], ours
POSITION_KV = {**dict.fromkeys(SHOULDER_ELBOW, 100.0), **dict.fromkeys(WRIST, 20.0)}  # [N·m·s/rad], ours
VELOCITY_KV = POSITION_KV  # [N·m·s/rad]: the same damping, now the whole law
FINGERS = ("finger_left", "finger_right")
FINGER_KP, FINGER_KV, FINGER_FORCE_N, FINGER_TRAVEL_M = 600.0, 30.0, 40.0, 0.045


def add_arm_actuators(arm: mujoco.MjSpec, actuation: ArmActuation) -> None:
    """Add one actuator set to an arm spec (``assets/denir/arm.xml``, before it is attached)."""
    for name in (*SHOULDER_ELBOW, *WRIST):
        joint = arm.joint(name)
        act = arm.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        limit = PEAK_TORQUE_NM[name]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-limit, limit]
        if actuation == "position":
            act.set_to_position(kp=POSITION_KP[name], kv=POSITION_KV[name])
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = list(joint.range)
        elif actuation == "velocity":
            act.set_to_velocity(kv=VELOCITY_KV[name])
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-MAX_SPEED_RAD_S[name], MAX_SPEED_RAD_S[name]]
        else:
            act.set_to_motor()
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-limit, limit]
    for name in FINGERS:
        act = arm.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=FINGER_KP, kv=FINGER_KV)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [0.0, FINGER_TRAVEL_M]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-FINGER_FORCE_N, FINGER_FORCE_N]
    if actuation == "torque":
        # The motors are the whole torque: MuJoCo adds no gravity compensation of its own to the arm.
        for body in arm.bodies:
            body.gravcomp = 0.0
        for name in (*SHOULDER_ELBOW, *WRIST):
            arm.joint(name).actgravcomp = False


@dataclass(frozen=True)
class TorqueLawModel:
    """What MuJoCo needs to run the torque law of one arm itself (``add_torque_law``): the Cartesian PD's
    stiffness [N/m ×3, N·m/rad ×3] and damping [N·s/m ×3, N·m·s/rad ×3] per world axis (linear, then
    angular), the joint damping of the force stage [N·m·s/rad], the reference orientation (w, x, y, z) the
    angular terms hold (the hand's commanded orientation when the force stage begins), and whether the arm's
    weight is compensated."""

    kp: tuple[float, float, float, float, float, float]
    kd: tuple[float, float, float, float, float, float]
    joint_kd: float
    reference_quat: tuple[float, float, float, float]
    compensate: bool


# The law's actuators on one arm (``{side}/`` prefixed), in command order after the seven motors.
LAW_PD = tuple(f"law/pd/{j}" for j in (*SHOULDER_ELBOW, *WRIST))  # the servo's joint PD: on (1) or off (0)
LAW_DAMP = tuple(f"law/damp/{j}" for j in (*SHOULDER_ELBOW, *WRIST))  # the force stage's joint damping: 1 or 0
LAW_CART = tuple(f"law/cart/{a}" for a in ("x", "y", "z", "rx", "ry", "rz"))  # the Cartesian PD: 1 or 0
LAW_PUSH = tuple(f"law/push/{a}" for a in ("x", "y", "z"))  # the hand's force plus the PD's reference term [N]
LAW_ACTUATORS = (*LAW_PD, *LAW_DAMP, *LAW_CART, *LAW_PUSH)


def reference_site(side: str) -> str:
    """The world-fixed frame the law's Cartesian actuators measure the hand from: at the world's origin (so
    an actuator's length is the hand's world coordinate), turned to the law's reference orientation."""
    return f"{side}/law/reference"


def add_torque_law(spec: mujoco.MjSpec, side: str, law: TorqueLawModel) -> tuple[str, ...]:
    """Make MuJoCo run the lab's torque law on the arm ``side`` of a compiled-to-be world (its motors on
    ``torque``), at every physics step, in C.

    The seven motors stay (their command: the feed-forward torque the controller sets per control tick) and
    lose their own limits: each joint's ``actuatorfrcrange`` (Baxter's peak torque) clamps the sum of every
    actuator on it, as the Python law clips its total. Beside them, per joint, the servo's PD
    (−kp q − kv q̇, MuJoCo's affine gain, times a command of 1 or 0) and the force stage's damping
    (−joint_kd q̇); per world axis, the Cartesian PD through a site transmission from ``{side}/tcp`` to the
    reference frame (−kp x − kd ẋ along the axis; τ = Jᵀ(gear · force) with MuJoCo's own Jacobian, and
    the angular axes measured as the rotation from the reference orientation, ``mju_quat2Vel``), times 1 or
    0, and three motors along the same axes for the phase's force plus the PD's reference term (kp · x_ref).
    The gear of each Cartesian actuator is its world axis in the reference frame. Gravity, when compensated,
    is MuJoCo's (arm bodies ``gravcomp = 1``, joints ``actuatorgravcomp``: inside the same clamp); the
    Coriolis terms and the fingers' weight come with the feed-forward. Returns the law's actuators' names, in
    command order (``LAW_ACTUATORS`` on the arm), for the arm's actuator group."""
    ref = reference_site(side)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.asarray(law.reference_quat, dtype=float))
    axes = rot.reshape(3, 3)  # columns: the reference frame's axes in the world; rows: the world's in it
    spec.worldbody.add_site(name=ref, pos=[0.0, 0.0, 0.0], quat=list(law.reference_quat))
    for name in (*SHOULDER_ELBOW, *WRIST):
        joint = spec.joint(f"{side}/{name}")
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.actfrcrange = [-PEAK_TORQUE_NM[name], PEAK_TORQUE_NM[name]]
        joint.actgravcomp = law.compensate
        motor = spec.actuator(f"{side}/{name}")
        motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE  # a term of the law: only the sum is limited
        motor.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
    if law.compensate:
        for body in spec.bodies:
            if body.name.startswith(f"{side}/") and "finger" not in body.name:
                body.gravcomp = 1.0

    def switched(name: str, gain: tuple[float, float, float]) -> Any:
        act = spec.add_actuator(name=f"{side}/{name}")
        act.gaintype = mujoco.mjtGain.mjGAIN_AFFINE  # force = ctrl · (gain[0] + gain[1] length + gain[2] velocity)
        act.gainprm[:3] = gain
        act.biastype = mujoco.mjtBias.mjBIAS_NONE
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [0.0, 1.0]
        return act

    for name, pd in zip((*SHOULDER_ELBOW, *WRIST), LAW_PD):
        act = switched(pd, (0.0, -POSITION_KP[name], -POSITION_KV[name]))
        act.trntype, act.target = mujoco.mjtTrn.mjTRN_JOINT, f"{side}/{name}"
    for name, damp in zip((*SHOULDER_ELBOW, *WRIST), LAW_DAMP):
        act = switched(damp, (0.0, 0.0, -law.joint_kd))
        act.trntype, act.target = mujoco.mjtTrn.mjTRN_JOINT, f"{side}/{name}"
    for i, cart in enumerate(LAW_CART):
        act = switched(cart, (0.0, -law.kp[i], -law.kd[i]))
        act.trntype, act.target, act.refsite = mujoco.mjtTrn.mjTRN_SITE, f"{side}/tcp", ref
        gear = np.zeros(6)
        gear[3 * (i // 3):3 * (i // 3) + 3] = axes[i % 3]  # world axis i in the reference frame
        act.gear = gear
    for i, push in enumerate(LAW_PUSH):
        act = spec.add_actuator(name=f"{side}/{push}", trntype=mujoco.mjtTrn.mjTRN_SITE, target=f"{side}/tcp")
        act.set_to_motor()
        act.refsite = ref
        act.gear = [*axes[i], 0.0, 0.0, 0.0]
    return tuple(f"{side}/{name}" for name in LAW_ACTUATORS)
