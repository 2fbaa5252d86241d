"""DE NIRO as one mobile manipulator: its arms on the driving base, the arena with the table, the fetch."""

import csv
import math

import mujoco
import numpy as np
import pytest

from dezniro.campaign.plan import make_plan
from dezniro.campaign.sweep import run_sweep
from dezniro.control.fetch import world_steps
from dezniro.control.sequence import StepConfig
from dezniro.errors import ScenarioError
from dezniro.kinematics.pose2 import Pose2
from dezniro.robots.actuators import PEAK_TORQUE_NM
from dezniro.kinematics.euler import rotation_from_rpy
from dezniro.robots.denir import ARM_JOINTS, ARMS, BASE_ROOT
from dezniro.tasks import load, task_of
from dezniro.workers.backends import LocalBackend

DENIRO_KG = 104.2  # the figure: base, torso and both arms with their grippers


def built_fetch(**overrides):
    sc = load("fetch-brick", [f"{k}={v}" for k, v in overrides.items()])
    return sc, task_of(sc).build(sc)


def test_the_floor_carries_the_whole_robot_and_the_tucked_arms_hold_within_baxters_limits():
    """At rest, arms tucked on their servos with gravity fed forward through the joints: the floor's contact
    normal forces (mj_contactForce, MuJoCo's own) carry DE NIRO's whole weight, the arm joints hold the tuck
    within 0.01 rad and no arm actuator exceeds Baxter's peak torque."""
    sc, built = built_fetch()
    episode, controller = built.episode, built.controller()
    model, data = episode.model, episode.data
    mass = float(model.body_subtreemass[model.body(BASE_ROOT).id])
    assert mass == pytest.approx(DENIRO_KG, abs=0.05)
    episode.reset(0)
    controller.reset(model, data)
    tuck = built.state.tucked
    for _ in range(200):  # 2 s, the base never docks from the start
        episode.step(controller(data))
    mujoco.mj_forward(model, data)
    floor, force, wrench = model.geom("floor").id, 0.0, np.zeros(6)
    robot_bodies = {b for b in range(model.nbody) if model.body_rootid[b] == model.body(BASE_ROOT).id}
    for k in range(data.ncon):
        c = data.contact[k]
        other = c.geom2 if c.geom1 == floor else c.geom1 if c.geom2 == floor else None
        if other is not None and model.geom_bodyid[other] in robot_bodies:
            mujoco.mj_contactForce(model, data, k, wrench)
            force += wrench[0] * abs(c.frame[2])
    g = -model.opt.gravity[2]
    assert force == pytest.approx(mass * g, rel=0.005)
    arms = data.qpos[list(built.state.arm_qadr)]
    assert np.abs(arms - np.array(tuck)).max() < 0.01
    for side in ARMS:
        for joint in ARM_JOINTS:
            assert abs(data.actuator(f"{side}/{joint}").force[0]) <= PEAK_TORQUE_NM[joint] + 1e-9


def test_the_table_and_its_steps_stand_where_its_placement_puts_them():
    """The table scene's frame placed in the arena: MuJoCo's compiled circle and brick agree with the table
    frame's points turned and moved (Pose2), and a step's pose in the table frame becomes the same world
    pose (its rotation composed with the table's heading)."""
    sc, built = built_fetch(**{"table.xy_m": "[2.5, 7.9]", "table.yaw_deg": "120.0"})
    model = built.episode.model
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    pose = Pose2(2.5, 7.9, math.radians(120.0))
    np.testing.assert_allclose(data.site("circle_green").xpos, pose.apply(np.array([0.75, -0.5, 0.775])), atol=1e-9)
    step = StepConfig(arm="left", xyz_m=(0.75, 0.5, 1.15), rpy=(0.0, math.pi, 0.0))
    (world,) = world_steps((step,), pose)
    np.testing.assert_allclose(world.xyz_m, pose.apply(np.array(step.xyz_m)), atol=1e-12)
    expected = np.zeros(9)
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, np.array(pose.quat()), np.array([0.0, 0.0, 1.0, 0.0]))  # R_y(pi)
    mujoco.mju_quat2Mat(expected, quat)
    np.testing.assert_allclose(rotation_from_rpy(*world.rpy), expected.reshape(3, 3), atol=1e-9)


def test_a_table_that_blocks_the_approach_is_one_line_naming_the_key():
    with pytest.raises(ScenarioError, match="key 'dock.approach_m'"):
        sc = load("fetch-brick", ["table.xy_m=[4.5, 7.0]"])  # the approach's start inside the block below
        task_of(sc).validate(sc)


def test_the_docking_error_sweep_places_the_brick_on_at_least_18_of_20_seeds(tmp_path):
    """The issue's bar: the base stops off its docking pose by a seeded error (up to 5 cm along each table
    axis and 3 degrees) and the arms, solved from the measured pose, still pass the brick and place it on
    green in at least 18 of 20 runs (each judged by its own file's criteria, from MuJoCo's state)."""
    plan = make_plan("fetch-docking-error")
    assert len(plan.runs) == 20
    out = tmp_path / "sweep"
    out.mkdir()
    run_sweep(plan, LocalBackend(2), out)
    with open(out / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 20
    errors = [float(r["dock_error_m"]) for r in rows if r.get("dock_error_m")]
    assert max(errors) > 0.04, "the drawn errors really move the base off its docking pose"
    assert sum(r["status"] == "succeeded" for r in rows) >= 18
    # and the arms moved from where the base stopped: every success's brick on green within 2 cm
    assert all(float(r["brick_target_error_m"]) <= 0.02 for r in rows if r["status"] == "succeeded")
