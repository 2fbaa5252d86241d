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

from typing import Literal

import mujoco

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
