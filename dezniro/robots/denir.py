"""DE NIRO, composed from its parts with MjSpec: wheeled base → torso → two arm mounts → two Baxter-geometry
arms, each with a parallel-jaw gripper (``assets/denir/``).

``attach`` adds the whole robot to a world spec at one of its frames. The base drives (``base = "wheeled"``,
its free joint and wheel servos kept) or is fixed to the floor (``"fixed"``: as if on its brakes; the free
joint, the wheel joints and their servos are removed). The arms get the scenario's actuator set, or are
``"rigid"``: no joints and no actuators, each body fixed where Baxter's tuck puts it (grippers open), for a
robot that drives with its arms still (what the servos of the tucked arms do, without their 18 degrees of
freedom; with MuJoCo's ``fusestatic`` the drive's physics costs 17 µs a step instead of 45).

Names: ``base/…`` (``base/chassis``, ``base/wheel_left``), ``torso/…``, ``left/…`` and ``right/…``
(``left/s0`` … ``left/w2``, ``left/tcp``, ``left/pad_left``). Actuator groups: ``base``, ``left_arm``,
``left_gripper``, ``right_arm``, ``right_gripper``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.paths import ASSETS_DIR
from dezniro.robots.actuators import ArmActuation, add_arm_actuators

ARMS = ("left", "right")
ARM_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
FINGERS = ("finger_left", "finger_right")
PADS = ("pad_left", "pad_right")
WHEELS = ("wheel_left", "wheel_right")
ARM_FILE = ASSETS_DIR / "denir" / "arm.xml"
TORSO_FILE = ASSETS_DIR / "denir" / "torso.xml"
BASE_FILE = ASSETS_DIR / "denir" / "base.xml"
BASE_ROOT = "base/chassis"  # the base's root body; in the arena its free joint is "base/root"
# Baxter's tucked arms, from Rethink's baxter_tools tuck_arms.py (left; the right mirrors s0, e0 and w0).
TUCKED_LEFT = (-1.0, -2.07, 3.0, 2.55, 0.0, 0.01, 0.0)
BaseMode = Literal["fixed", "wheeled"]
ArmMode = ArmActuation | Literal["rigid"]


@dataclass(frozen=True)
class DenirConfig:
    """The robot a scenario uses: the arms' actuator set (or rigid arms) and whether the base drives.
    ``left_arm`` / ``right_arm`` give one arm its own set instead of ``arms``, as Baxter runs each limb in its
    own control mode (a torque scenario's idle arm holds on its position servos)."""

    arms: ArmMode = "position"
    base: BaseMode = "fixed"
    left_arm: ArmMode | None = None
    right_arm: ArmMode | None = None

    def arm_mode(self, side: str) -> ArmMode:
        """The actuator set (or ``rigid``) of the arm on ``side``."""
        own = self.left_arm if side == "left" else self.right_arm
        return own if own is not None else self.arms

    @classmethod
    def one_arm(cls, side: str, mode: ArmActuation) -> DenirConfig:
        """The arm on ``side`` on ``mode``'s actuators, the other holding on its position servos (the labs
        move one arm at a time)."""
        if side == "left":
            return cls(arms=mode, right_arm="position")
        return cls(arms=mode, left_arm="position")


def attach(world: mujoco.MjSpec, frame: str, config: DenirConfig) -> dict[str, tuple[str, ...]]:
    """Add DE NIRO to ``world`` at its frame ``frame``; returns the actuator groups."""
    base = mujoco.MjSpec.from_file(str(BASE_FILE))
    if config.base == "fixed":
        for joint in list(base.joints):
            base.delete(joint)
        for act in list(base.actuators):
            base.delete(act)
        for key in list(base.keys):
            base.delete(key)
    world.attach(base, prefix="base/", frame=world.frame(frame))
    world.attach(mujoco.MjSpec.from_file(str(TORSO_FILE)), prefix="torso/", frame=world.frame("base/torso_mount"))
    for side in ARMS:
        arm = mujoco.MjSpec.from_file(str(ARM_FILE))
        mode = config.arm_mode(side)
        if mode == "rigid":
            freeze(arm, {**dict(zip(ARM_JOINTS, tucked(side))), **open_fingers()})
        else:
            add_arm_actuators(arm, mode)
        if config.base == "wheeled" or mode == "rigid":
            # MuJoCo's gravity compensation is a force on each body, which under a free joint lifts the
            # whole robot too (by the arms' 40 kg): on a driving base, the arms' weight is carried by the
            # floor and their joint servos, as on the real robot.
            for body in arm.bodies:
                body.gravcomp = 0.0
        for key in list(arm.keys):  # the arm's own keyframe does not fit the whole model: see home_qpos
            arm.delete(key)
        world.attach(arm, prefix=f"{side}/", frame=world.frame(f"torso/{side}_mount"))
    for key in list(world.keys):
        world.delete(key)
    return groups(config)


def groups(config: DenirConfig) -> dict[str, tuple[str, ...]]:
    """The actuator groups: each arm, each gripper, and the base when it drives."""
    out: dict[str, tuple[str, ...]] = {}
    if config.base == "wheeled":
        out["base"] = tuple(f"base/{w}" for w in WHEELS)
    for side in ARMS:
        if config.arm_mode(side) == "rigid":
            continue
        out[f"{side}_arm"] = tuple(f"{side}/{j}" for j in ARM_JOINTS)
        out[f"{side}_gripper"] = tuple(f"{side}/{f}" for f in FINGERS)
    return out


def freeze(arm: mujoco.MjSpec, qpos: dict[str, float]) -> None:
    """Remove every joint of an arm spec, each body fixed where the joint's value in ``qpos`` [rad or m] put it.

    A hinge turns its body about the joint's axis through the body's origin, a slide moves it along its axis
    (the arm file's joints sit at their bodies' origins: checked), so the fixed body's frame is its frame
    composed with that motion; a test checks every geom against the jointed arm at the same values.
    """
    for joint in list(arm.joints):
        body, value = joint.parent, qpos[joint.name]
        if np.any(joint.pos):
            raise ValueError(f"{ARM_FILE}: joint {joint.name} is not at its body's origin; freeze cannot fix it")
        axis = np.asarray(joint.axis, dtype=float) / np.linalg.norm(joint.axis)
        if joint.type == mujoco.mjtJoint.mjJNT_HINGE:
            turn, quat = np.zeros(4), np.zeros(4)
            mujoco.mju_axisAngle2Quat(turn, axis, value)
            mujoco.mju_mulQuat(quat, np.asarray(body.quat, dtype=float), turn)
            body.quat = quat
        elif joint.type == mujoco.mjtJoint.mjJNT_SLIDE:
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, np.asarray(body.quat, dtype=float))
            body.pos = np.asarray(body.pos, dtype=float) + rot.reshape(3, 3) @ axis * value
        else:
            raise ValueError(f"{ARM_FILE}: joint {joint.name} is neither a hinge nor a slide; freeze cannot fix it")
        arm.delete(joint)


def open_fingers() -> dict[str, float]:
    """The fingers' positions in the arm file's ``home`` keyframe (the gripper open) [m]."""
    arm = mujoco.MjModel.from_xml_path(str(ARM_FILE))
    key = arm.key("home")
    return {f: float(key.qpos[arm.jnt_qposadr[arm.joint(f).id]]) for f in FINGERS}


def pad_geoms(side: str) -> tuple[str, ...]:
    """The geoms of one gripper's two finger pads: a hold is both touching the object."""
    return tuple(f"{side}/{p}" for p in PADS)


def joint_qpos_indices(model: mujoco.MjModel, side: str) -> list[int]:
    """qpos addresses of one arm's seven joints."""
    return [int(model.jnt_qposadr[model.joint(f"{side}/{n}").id]) for n in ARM_JOINTS]


def joint_dof_indices(model: mujoco.MjModel, side: str) -> list[int]:
    """dof addresses of one arm's seven joints."""
    return [int(model.jnt_dofadr[model.joint(f"{side}/{n}").id]) for n in ARM_JOINTS]


def tucked(side: str) -> tuple[float, ...]:
    """Baxter's tucked pose for one arm [rad]."""
    if side == "left":
        return TUCKED_LEFT
    s0, s1, e0, e1, w0, w1, w2 = TUCKED_LEFT
    return (-s0, s1, -e0, e1, -w0, w1, w2)


def arm_qpos(model: mujoco.MjModel, qpos: NDArray[np.float64], pose: str = "home") -> NDArray[np.float64]:
    """``qpos`` with both arms in the arm file's ``home`` pose (Baxter's neutral, gripper open) or ``tucked``
    (gripper open)."""
    arm = mujoco.MjModel.from_xml_path(str(ARM_FILE))
    key = arm.key("home")
    out = qpos.copy()
    for side in ARMS:
        for k, name in enumerate((*ARM_JOINTS, *FINGERS)):
            j_arm = mujoco.mj_name2id(arm, mujoco.mjtObj.mjOBJ_JOINT, name)
            value = key.qpos[arm.jnt_qposadr[j_arm]]
            if pose == "tucked" and k < len(ARM_JOINTS):
                value = tucked(side)[k]
            out[model.jnt_qposadr[model.joint(f"{side}/{name}").id]] = value
    return out


def arm_only_model(spec: mujoco.MjSpec, side: str) -> mujoco.MjModel:
    """A copy of a world whose only joints are one arm's seven (every other body fixed where its joints' zero
    puts it) and without actuators: what mink needs to solve for that arm. Its QP then has 7 variables instead
    of the whole robot's; the arm's hand is where it is in the whole world for the same seven angles (test)."""
    arm = spec.copy()
    keep = {f"{side}/{j}" for j in ARM_JOINTS}
    for joint in list(arm.joints):
        if joint.name not in keep:
            arm.delete(joint)
    for act in list(arm.actuators):
        arm.delete(act)
    for key in list(arm.keys):
        arm.delete(key)
    return arm.compile()
