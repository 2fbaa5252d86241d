"""Velocity control of one arm: bad input, unreachable poses, limits, and controllers that only read."""

import json
import re
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from dezniro.paths import SCENARIOS_DIR
from dezniro.tasks import load
from dezniro.tasks.base import HEADLESS
from dezniro.tasks.velocity import VelocityTask

EXE = [sys.executable, "-m", "dezniro.cli"]
CIRCLE = (SCENARIOS_DIR / "velocity-circle.toml").read_text()


def bad(tmp_path, pattern, new, text=CIRCLE):
    changed, n = re.subn(pattern, new, text, count=1, flags=re.MULTILINE)
    assert n == 1, pattern
    path = tmp_path / "bad.toml"
    path.write_text(changed)
    proc = subprocess.run([*EXE, str(path), "--no-video", "--out", str(tmp_path / "o")], capture_output=True,
                          text=True, timeout=300)
    return proc


@pytest.mark.parametrize("pattern,new,key", [
    (r"^epsilon = 1e-10$", "epsilon = 0.0", "controller.epsilon"),
    (r"^epsilon = 1e-10$", "epsilon = -1e-3", "controller.epsilon"),
    (r"^radius_m = 0.05 .*$", "radius_m = 0.0", "reference.radius_m"),
    (r"^twist_dt_s = 0.01$", "twist_dt_s = 0.0", "controller.twist_dt_s"),
    (r"^rpy = \[-3.14159265, 0.0, 3.14159265\]$", "rpy = [0.0, 3.14]", "reference.rpy"),
    (r'^kind = "pinv"$', 'kind = "pinv"\nsecondary = "elbow"\nobstacle = "ghost"', "controller.obstacle"),
])
def test_bad_input_is_one_line_naming_the_key(tmp_path, pattern, new, key):
    proc = bad(tmp_path, pattern, new)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr and f"key '{key}" in lines[0] and "bad.toml" in lines[0]


def test_a_pose_out_of_reach_stops_the_run_before_anything_moves(tmp_path):
    proc = bad(tmp_path, r"^xyz_m = \[0.75, 0.1, 1.23\] .*$", "xyz_m = [1.6, 0.1, 1.23]")
    assert proc.returncode == 1, proc.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["unreachable"] is True and m["success"] is False
    assert re.search(r"residual \d+\.\d cm and \d+\.\d°", m["reason"])
    assert not (tmp_path / "o" / "trajectory.npz").exists(), "nothing was simulated"


def test_speed_limits_clamp_and_are_counted():
    """A circle in 0.4 s asks for far more than the joints' speed limits: the commands are scaled to the
    limits (never beyond) and the clamped ticks counted."""
    sc = load("velocity-circle", ["reference.circle_s=0.4", "duration_s=4.0"])
    task = VelocityTask()
    setup = task.setup(sc)
    from dezniro.tasks.base import simulate

    arrays = simulate(setup, sc, HEADLESS)
    m = task.measure(sc, setup, arrays)
    model = setup.episode.model
    acts = [model.actuator(a).id for a in setup.episode.groups["left_arm"]]
    limits = np.abs(model.actuator_ctrlrange[acts]).min(axis=1)
    assert m["clamped_ticks"] > 10
    assert np.all(np.abs(arrays["ctrl"][:, acts]) <= limits + 1e-12)


@pytest.mark.parametrize("name", ["velocity-elbow-avoid", "velocity-circle-mink", "velocity-watchdog"])
def test_controllers_only_read_the_state(name):
    """A controller call leaves MjData exactly as it found it."""
    sc = load(name)
    setup = VelocityTask().setup(sc)
    ep = setup.episode
    ep.reset()
    setup.controller.reset(ep.model, ep.data)
    ep.run_ticks(setup.controller, 250)  # past the sphere's appearance and the command stop
    before = mujoco.MjData(ep.model)
    mujoco.mj_copyData(before, ep.model, ep.data)
    setup.controller(ep.data)
    for field in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart", "mocap_pos", "xpos", "site_xpos", "qfrc_bias"):
        assert np.array_equal(getattr(before, field), getattr(ep.data, field)), field


def test_the_null_space_is_why_the_hand_holds():
    """The same elbow escape with and without the projector: the elbow gets away in both, the hand stays put
    only with it (the lab's point, measured)."""
    with_n = VelocityTask().run(load("velocity-elbow-avoid"), HEADLESS).metrics
    without = VelocityTask().run(load("velocity-elbow-no-projection"), HEADLESS).metrics
    assert with_n["elbow_clearance_gain_m"] > 0.05 and without["elbow_clearance_gain_m"] > 0.05
    assert with_n["hand_moved_mm"] < 1.0 < 10 * with_n["hand_moved_mm"] < without["hand_moved_mm"]


def test_the_other_arm_holds_still():
    m = VelocityTask().run(load("velocity-circle"), HEADLESS).metrics
    assert m["other_arm_drift_m"] < 1e-4
