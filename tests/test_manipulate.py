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
from dezniro.tasks import load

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
    """The lab met this one: the left hand at [0.75, 0.5, 0.25] in Baxter's base frame (0.93 m up in ours)
    held horizontally, the hand-over the lab found infeasible (brick-pass-lab-handover)."""
    out = tmp_path / "o"
    proc = subprocess.run([*EXE, "brick-pass-lab-handover", "--no-video", "--out", str(out)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 1
    m = json.loads((out / "metrics.json").read_text())
    assert m["success"] is False and m["unreachable"] is True
    assert "step 5" in m["reason"] and "[0.75, 0.5, 1.18]" in m["reason"]
    assert re.search(r"residual \d+\.\d cm and \d+\.\d°", m["reason"])
    assert "(as the scenario file expects)" in proc.stdout + proc.stderr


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


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_brick_pass_survives_a_perturbed_start(seed, tmp_path):
    report = runner.execute(load("brick-pass", [f"seed={seed}"]), tmp_path, video=False)
    assert report.metrics["success"] is True, report.metrics.get("reason")


def test_grasps_hold_by_friction_alone():
    """No equality constraint, mocap body or weld anywhere in the world the brick scenarios build."""
    import mujoco

    from dezniro.tasks.manipulate import ManipulateTask

    for name in ("brick-pass", "pick-place"):
        model = ManipulateTask().build(load(name)).episode.model
        assert model.neq == 0 and model.nmocap == 0
        assert model.opt.gravity[2] == pytest.approx(-9.81)
        assert "base/root" not in [model.joint(i).name for i in range(model.njnt)], "the base is fixed here"
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso/body") >= 0


def test_lab_seed_perturbation_is_within_the_stated_range():
    from dezniro.scenes.objects import start_pose

    brick = load("brick-pass").params.bricks[0]
    for seed in range(1, 50):
        pos, quat = start_pose(brick, seed)
        assert abs(pos[0] - 0.75) <= 0.01 and abs(pos[1] - 0.5) <= 0.01
        assert abs(math.degrees(2 * math.atan2(quat[3], quat[0]))) <= 5.0
    pos, quat = start_pose(brick, 0)
    assert pos.tolist() == [0.75, 0.5, 0.9] and quat.tolist() == [1.0, 0.0, 0.0, 0.0]


def test_the_seed_moves_the_brick_at_reset_not_the_model():
    """One compiled model serves every seed: reset(seed) puts the brick where the seed says."""
    from dezniro.scenes.objects import start_pose
    from dezniro.tasks.manipulate import ManipulateTask

    sc = load("brick-pass")
    episode = ManipulateTask().build(sc).episode
    for seed in (0, 7):
        episode.reset(seed)
        expected, _ = start_pose(sc.params.bricks[0], seed)
        assert episode.data.body("brick").xpos.tolist() == expected.tolist()


def test_two_arms_from_one_description():
    from dezniro.tasks.manipulate import ManipulateTask

    model = ManipulateTask().build(load("brick-pass")).episode.model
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
