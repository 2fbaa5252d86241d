"""Build the interaction lab's world: the table scene with the arm description attached twice."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.paths import ASSETS_DIR
from dezniro.robots.denir import ARM_FILE, ARM_JOINTS, ARMS, FINGERS

TABLE_TOP_Z_M = 0.775  # from the lab sheet
CIRCLES_XY_M = {"blue": (0.75, 0.5), "red": (0.75, 0.0), "green": (0.75, -0.5)}  # from the lab sheet
BRICK_HALF_HEIGHT_M = 0.125  # the lab's brick is 0.25 m tall
SCENE_FILE = ASSETS_DIR / "denir" / "scene.xml"


@dataclass(frozen=True)
class BrickPose:
    """Where the brick starts: its centre on the table [m] and its yaw [rad]."""

    x_m: float
    y_m: float
    yaw_rad: float = 0.0


def build_spec(brick: BrickPose) -> mujoco.MjSpec:
    """The scene with ``left/`` and ``right/`` arms attached at their mounts and the brick placed."""
    spec = mujoco.MjSpec.from_file(str(SCENE_FILE))
    for side in ARMS:
        arm = mujoco.MjSpec.from_file(str(ARM_FILE))
        spec.attach(arm, prefix=f"{side}/", frame=spec.frame(f"{side}_mount"))
    body = spec.body("brick")
    body.pos = [brick.x_m, brick.y_m, TABLE_TOP_Z_M + BRICK_HALF_HEIGHT_M]
    body.quat = [math.cos(brick.yaw_rad / 2), 0.0, 0.0, math.sin(brick.yaw_rad / 2)]
    for key in list(spec.keys):  # the attached files' keyframes do not fit the whole model
        spec.delete(key)
    return spec


def home_qpos(model: mujoco.MjModel) -> NDArray[np.float64]:
    """qpos with both arms in the arm file's ``home`` pose and the brick where the spec put it."""
    arm = mujoco.MjModel.from_xml_path(str(ARM_FILE))
    key = arm.key("home")
    qpos = model.qpos0.copy()
    for side in ARMS:
        for name in (*ARM_JOINTS, *FINGERS):
            j_arm = mujoco.mj_name2id(arm, mujoco.mjtObj.mjOBJ_JOINT, name)
            j = model.joint(f"{side}/{name}").id
            qpos[model.jnt_qposadr[j]] = key.qpos[arm.jnt_qposadr[j_arm]]
    return qpos
