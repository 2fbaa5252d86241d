"""DE NIRO as one mobile manipulator's world: the interaction lab's table scene (``assets/scenes/table.xml``:
its physics, floor and light, the table with its circles, the scenario's objects) standing in the planning
lab's arena (the occupancy map's walls), and the whole robot on its driving base with both arms jointed.

The table scene is placed at a pose of the arena (``Pose2``: where the table scene's origin, where DE NIRO
stands at the table facing +x, lies in the arena): its bodies and cameras are moved there, and everything
keeps its name (``table_top``, ``circle_green``, the objects', the ``overview`` camera), so the interaction
lab's probes and IK read it as in the table scene. The arena's top-down camera replaces the table's, and a
camera on the base follows the robot.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dezniro.kinematics.pose2 import Pose2
from dezniro.plan.grid import OccupancyMap
from dezniro.robots import denir
from dezniro.scenes.arena import ARENA_FILE, add_arena
from dezniro.scenes.objects import ObjectsConfig, add_objects
from dezniro.scenes.table import TABLE_FILE, World

FOLLOW_CAMERA = "follow"
# The follow camera, in the table frame as DE NIRO stands docked (it keeps this offset from the base and its
# world orientation while the base drives): off the robot's right side, looking at the table's middle.
FOLLOW_FROM_M = (-0.6, -2.7, 2.2)
FOLLOW_AT_M = (0.75, 0.0, 0.85)


def build(grid: OccupancyMap, table_pose: Pose2, objects: ObjectsConfig) -> tuple[World, list[str]]:
    """The table scene with its objects moved to ``table_pose`` in the arena, the map's walls, DE NIRO at the
    arena's origin (its base driving, its arms on joint position servos: the arms' gravity is the
    controllers' to compensate, through the arm joints), and the cameras; returns the world and the wall
    geoms' names."""
    spec = mujoco.MjSpec.from_file(str(TABLE_FILE))
    add_objects(spec, objects)
    spec.delete(spec.camera("top_down"))
    scene = spec.compile()  # the table scene's own frames, whichever way its file writes an orientation
    turn = np.array(table_pose.quat())
    for element, quat in [*((b, scene.body(b.name).quat) for b in spec.worldbody.bodies),
                          *((c, scene.cam(c.name).quat) for c in spec.worldbody.cameras)]:
        element.pos = table_pose.apply(np.asarray(element.pos, dtype=float))
        moved = np.zeros(4)
        mujoco.mju_mulQuat(moved, turn, np.asarray(quat, dtype=float))
        element.quat, element.alt.type = moved, mujoco.mjtOrientation.mjORIENTATION_QUAT
    arena = mujoco.MjModel.from_xml_path(str(ARENA_FILE))  # the arena's top-down camera, over the whole map
    top = arena.cam("top_down")
    spec.worldbody.add_camera(name="top_down", pos=top.pos, quat=top.quat, fovy=float(top.fovy[0]))
    groups = denir.attach(spec, "denir", denir.DenirConfig(arms="position", base="wheeled"))
    walls = add_arena(spec, grid)
    add_follow_camera(spec, table_pose)
    return World(spec, groups), walls


def add_follow_camera(spec: mujoco.MjSpec, table_pose: Pose2) -> None:
    """A camera on the base (MuJoCo's ``track`` mode: its offset from the base and its orientation fixed in
    the world), framing the table from behind DE NIRO when it is docked; at the model's reference pose the
    base stands at the arena's origin facing +x, so the offset is the table frame's, turned into the world."""
    rot = table_pose.rotation()
    eye = rot @ np.array(FOLLOW_FROM_M)
    forward = rot @ (np.array(FOLLOW_AT_M) - np.array(FOLLOW_FROM_M))
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rot_cam = np.column_stack([right, up, -forward])  # a camera looks along its −z, its image's up is +y
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot_cam.flatten())
    spec.body(denir.BASE_ROOT).add_camera(name=FOLLOW_CAMERA, mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACK, pos=eye,
                                         quat=quat, fovy=50.0)
