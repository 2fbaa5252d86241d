"""The interaction lab's position-control scenarios: bad steps, unreachable poses, robustness, honesty."""

import json
import math
import re
import subprocess
import sys

import pytest

from dezniro import runner
from dezniro.control.script import Script
from dezniro.paths import SCENARIOS_DIR
from dezniro.scenario import load

EXE = [sys.executable, "-m", "dezniro.cli"]
PASS = (SCENARIOS_DIR / "brick-pass.toml").read_text()


def variant(tmp_path, pattern, new):
    text, n = re.subn(pattern, new, PASS, count=1, flags=re.MULTILINE)
    assert n == 1, pattern
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return str(path)


def one_line(path, *fragments):
    proc = subprocess.run([*EXE, path, "--no-video"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    for f in fragments:
        assert f in lines[0], lines[0]


def test_unknown_arm(tmp_path):
    one_line(variant(tmp_path, r'^arm = "right"$', 'arm = "middle"'), "bad.toml", "steps[5].arm", "'left', 'right'")


def test_rpy_with_two_angles(tmp_path):
    one_line(variant(tmp_path, r"^rpy = \[0.0, 3.14159265, 0.0\]$", "rpy = [0.0, 3.14159265]"), "steps[0].rpy",
             "3 items")


def test_gripper_command_neither_open_nor_close(tmp_path):
    one_line(variant(tmp_path, r'^gripper = "close"$', 'gripper = "squeeze"'), "steps[2].gripper", "'open', 'close'")


def test_step_with_nothing_to_do(tmp_path):
    one_line(variant(tmp_path, r'^gripper = "close"\nwait_s = 1.0$', "wait_s = 0.0"), "steps[2]", "nothing to do")


def test_pose_without_orientation(tmp_path):
    one_line(variant(tmp_path, r"^rpy = \[0.0, 3.14159265, 0.0\]\nmove_s = 2.5$", "move_s = 2.5"), "steps[0].rpy",
             "missing")


def test_unreachable_pose_fails_with_residuals(tmp_path):
    # The lab met this one: the left hand at [0.75, 0.5, 0.25] held horizontally.
    path = variant(tmp_path, r'^xyz_m = \[0.75, 0.12, 1.2\]$', "xyz_m = [0.75, 0.5, 0.25]")
    out = tmp_path / "o"
    proc = subprocess.run([*EXE, path, "--no-video", "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1
    m = json.loads((out / "metrics.json").read_text())
    assert m["success"] is False and m["unreachable"] is True
    assert "step 5" in m["reason"] and "[0.75, 0.5, 0.25]" in m["reason"]
    assert re.search(r"residual \d+\.\d cm and \d+\.\d°", m["reason"])


def test_script_builds_the_same_steps_as_the_file():
    sc = load("pick-place")
    script = Script()
    left = script.arm("left")
    left.servo_to_pose([0.75, 0.5, 1.15], rpy=[0.0, 3.14159265, 0.0], move_s=2.5, label="above blue")
    left.servo_to_pose([0.75, 0.5, 0.975], rpy=[0.0, 3.14159265, 0.0], move_s=1.5, label="down to the brick")
    left.gripper_close()
    assert script.steps == sc.params.steps[:3]
    with pytest.raises(ValueError, match="unknown arm"):
        script.arm("middle")


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_brick_pass_survives_a_perturbed_start(seed, tmp_path):
    report = runner.execute(load("brick-pass", [f"seed={seed}"]), tmp_path, video=False)
    assert report.metrics["success"] is True, report.metrics.get("reason")


def test_grasps_hold_by_friction_alone():
    """No equality constraint, mocap body or weld anywhere in the world the scenarios build."""
    from dezniro.interact.scene import BrickPose, build_spec

    model = build_spec(BrickPose(0.75, 0.5)).compile()
    assert model.neq == 0 and model.nmocap == 0
    assert model.opt.gravity[2] == pytest.approx(-9.81)


def test_lab_seed_perturbation_is_within_the_stated_range():
    from dezniro.tasks.manipulate import brick_pose

    p = load("brick-pass").params
    for seed in range(1, 50):
        pose = brick_pose(p, seed)
        assert abs(pose.x_m - 0.75) <= 0.01 and abs(pose.y_m - 0.5) <= 0.01
        assert abs(math.degrees(pose.yaw_rad)) <= 5.0
    assert brick_pose(p, 0).yaw_rad == 0.0


def test_assembled_world_steps_under_random_control_without_warnings(random_control_check):
    import mujoco

    from dezniro.interact.scene import BrickPose, build_spec, home_qpos

    model = build_spec(BrickPose(0.75, 0.5)).compile()
    data = mujoco.MjData(model)
    data.qpos[:] = home_qpos(model)
    random_control_check(model, data)
    # Two arms from one description: the same joints under both prefixes.
    names = [model.joint(i).name for i in range(model.njnt)]
    for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"):
        assert f"left/{j}" in names and f"right/{j}" in names


def test_saved_model_replays_the_run_bit_for_bit(tmp_path):
    """scene.mjb is the model that ran: replaying the logged controls from the logged state (qpos, qvel and
    the solver's warm start) reproduces the trajectory exactly, contacts and all."""
    import mujoco
    import numpy as np

    runner.execute(load("brick-pass", ["duration_s=6.0"]), tmp_path, video=False)
    model = mujoco.MjModel.from_binary_path(str(tmp_path / "scene.mjb"))
    data = mujoco.MjData(model)
    traj = np.load(tmp_path / "trajectory.npz")
    data.qpos[:], data.qvel[:] = traj["qpos"][0], traj["qvel"][0]
    data.qacc_warmstart[:] = traj["qacc_warmstart"][0]
    for k in range(len(traj["time"]) - 1):
        assert np.array_equal(data.qpos, traj["qpos"][k]), k
        data.ctrl[:] = traj["ctrl"][k]
        mujoco.mj_step(model, data, 5)
    # The XML is for reading: MjSpec's writer rounds numbers, so a replay in it stays close, not exact.
    assert mujoco.MjModel.from_xml_path(str(tmp_path / "scene.xml")).nq == model.nq
