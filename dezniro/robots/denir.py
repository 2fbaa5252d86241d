"""DE NIRO's names: two Baxter-geometry arms, each with a parallel-jaw gripper, and their actuator groups."""

from __future__ import annotations

import mujoco

from dezniro.paths import ASSETS_DIR

ARMS = ("left", "right")
ARM_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
FINGERS = ("finger_left", "finger_right")
PADS = ("pad_left", "pad_right")
ARM_FILE = ASSETS_DIR / "denir" / "part.xml"


def arm_groups() -> dict[str, tuple[str, ...]]:
    """The actuator groups of the two arms: ``left_arm``, ``left_gripper``, ``right_arm``, ``right_gripper``."""
    out: dict[str, tuple[str, ...]] = {}
    for side in ARMS:
        out[f"{side}_arm"] = tuple(f"{side}/{j}" for j in ARM_JOINTS)
        out[f"{side}_gripper"] = tuple(f"{side}/{f}" for f in FINGERS)
    return out


def pad_geoms(side: str) -> tuple[str, ...]:
    """The geoms of one gripper's two finger pads: a hold is both touching the object."""
    return tuple(f"{side}/{p}" for p in PADS)


def joint_qpos_indices(model: mujoco.MjModel, side: str) -> list[int]:
    """qpos addresses of one arm's seven joints."""
    return [int(model.jnt_qposadr[model.joint(f"{side}/{n}").id]) for n in ARM_JOINTS]


def joint_dof_indices(model: mujoco.MjModel, side: str) -> list[int]:
    """dof addresses of one arm's seven joints."""
    return [int(model.jnt_dofadr[model.joint(f"{side}/{n}").id]) for n in ARM_JOINTS]
