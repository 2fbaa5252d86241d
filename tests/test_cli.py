"""The run-scenario command: outputs, exit codes, one-line errors, --force, Ctrl-C, divergence."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import imported_by

from dezniro import cli, runner
from dezniro.tasks import load

EXE = [sys.executable, "-m", "dezniro.cli"]


def run_cli(*args, timeout=300):
    return subprocess.run([*EXE, *args], capture_output=True, text=True, timeout=timeout)


def assert_one_line_error(proc, *fragments):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for fragment in fragments:
        assert fragment in lines[0]


def test_list_names_every_scenario():
    proc = run_cli("--list")
    assert proc.returncode == 0
    for name in ("arm-pid", "arm-gain-sweep", "arm-payload", "arm-payload-tuned", "arm-payload-feedforward"):
        assert name in proc.stdout


@pytest.mark.parametrize("args", [("--help",), ("--list",)])
def test_help_and_list_never_load_the_physics(args):
    """``--help`` and ``--list`` answer from the files alone: MuJoCo and every other heavy library stay
    unloaded (each is seconds of a short command's start)."""
    loaded, proc = imported_by(*args)
    assert proc.returncode == 0 and proc.stdout
    assert loaded == set(), loaded


def test_a_run_loads_what_its_task_needs_and_nothing_else(tmp_path):
    """A headless arm run loads MuJoCo, and none of what other tasks need: mink and its QP solvers (IK),
    scipy's rotations, planners, optimiser and statistics, Ray, dm_control, Gymnasium; no plotting library
    (its plots are SVG written by the package)."""
    loaded, proc = imported_by("arm-pid", "--no-video", "--out", str(tmp_path / "run"))
    assert (tmp_path / "run" / "metrics.json").is_file(), proc.stderr
    assert loaded - {"imageio"} == {"mujoco"}, loaded  # imageio: 16 ms, the video's writer


def test_outputs_of_a_headless_run(tmp_path):
    out = tmp_path / "run"
    assert cli.main(["arm-pid", "--out", str(out), "--no-video"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success"] is True and "reason" not in metrics
    assert all(k in metrics for k in ("max_target_error_m", "peak_torque_q1_Nm", "duration_s"))
    traj = np.load(out / "trajectory.npz")
    for key in ("time", "qpos", "qvel", "ctrl", "pos/ee", "quat/ee", "target/xyz", "target/q_ref"):
        assert key in traj.files
    assert traj["qpos"].shape == (len(traj["time"]), 3)
    np.testing.assert_allclose(np.linalg.norm(traj["quat/ee"], axis=1), 1.0)
    assert (out / "joint_error.svg").stat().st_size > 0
    assert not (out / "video.mp4").exists()
    assert not list(out.glob(".*partial*"))


def test_a_lean_run_writes_its_verdict_and_record_only(tmp_path):
    """``--outputs lean``: metrics.json and run.json, the same metrics as a full run, nothing else (the
    exit code is the verdict's)."""
    lean, full = tmp_path / "lean", tmp_path / "full"
    assert cli.main(["arm-pid", "--out", str(lean), "--outputs", "lean"]) == 0
    assert cli.main(["arm-pid", "--out", str(full), "--no-video"]) == 0
    assert {p.name for p in lean.iterdir()} == {"metrics.json", "run.json"}
    assert json.loads((lean / "run.json").read_text())["outputs"] == "lean"
    strip = lambda m: {k: v for k, v in m.items() if not k.endswith("_wall_s")}  # noqa: E731
    assert strip(json.loads((lean / "metrics.json").read_text())) == strip(
        json.loads((full / "metrics.json").read_text()))


def test_scene_xml_reloads_as_the_model_that_ran(tmp_path):
    import mujoco

    out = tmp_path / "run"
    assert cli.main(["arm-payload-tuned", "--out", str(out), "--no-video"]) == 0
    model = mujoco.MjModel.from_xml_path(str(out / "scene.xml"))
    ee = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "ee")
    assert model.body_mass[ee] == pytest.approx(30.0)
    # Replaying the logged controls in the saved model reproduces the logged trajectory.
    traj = np.load(out / "trajectory.npz")
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    for k in range(200):
        np.testing.assert_array_equal(data.qpos, traj["qpos"][k])
        data.ctrl[:] = traj["ctrl"][k]
        mujoco.mj_step(model, data)


def test_failed_task_exits_1_with_reason(tmp_path):
    out = tmp_path / "run"
    proc = run_cli("arm-payload", "--out", str(out), "--no-video")
    assert proc.returncode == 1
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success"] is False and "max_target_error_m" in metrics["reason"]
    assert "as the scenario file expects" in proc.stdout


def test_unknown_scenario_exits_2_listing_names():
    assert_one_line_error(run_cli("arm-pdi"), "unknown scenario 'arm-pdi'", "arm-pid")


def test_bad_set_exits_2(tmp_path):
    assert_one_line_error(run_cli("arm-pid", "--out", str(tmp_path / "o"), "--set", "duration_s=-3"),
                          "arm-pid.toml", "key 'duration_s'", "> 0")
    assert not (tmp_path / "o").exists(), "bad input must not create the output folder"


def test_bad_file_exits_2(tmp_path):
    bad = tmp_path / "broken.toml"
    bad.write_text("task = 'arm-targets'\nduration_s = [\n")
    assert_one_line_error(run_cli(str(bad)), "broken.toml", "malformed TOML")


def test_existing_output_folder_needs_force(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    keep = out / "keep.txt"
    keep.write_text("precious")
    assert_one_line_error(run_cli("arm-pid", "--out", str(out), "--no-video"), "already exists", "--force")
    assert keep.read_text() == "precious"
    # --force replaces a previous run; a folder with other files in it is never cleared (tests/test_faults.py)
    assert_one_line_error(run_cli("arm-pid", "--out", str(out), "--no-video", "--force"), "not a run's")
    assert keep.read_text() == "precious"
    keep.unlink()
    assert run_cli("arm-pid", "--out", str(out), "--no-video").returncode == 0
    assert run_cli("arm-pid", "--out", str(out), "--no-video", "--force").returncode == 0


def test_json_flag_prints_metrics(tmp_path):
    proc = run_cli("arm-pid", "--out", str(tmp_path / "o"), "--no-video", "--json")
    assert json.loads(proc.stdout)["success"] is True


def test_diverged_simulation_is_a_failed_run(tmp_path, monkeypatch):
    from dezniro.control import pid

    monkeypatch.setattr(pid.JointPid, "__call__", lambda self, *a: [float("nan")] * 3)
    report = runner.execute(load("arm-pid"), tmp_path, video=False)
    assert report.exit_code == 1
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["success"] is False and metrics["diverged"] is True and "diverged" in metrics["reason"]


def test_ctrl_c_leaves_no_half_written_video(tmp_path):
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    # A shell without job control starts background jobs with SIGINT ignored, and Python then never raises
    # KeyboardInterrupt; give the child the default handler a terminal's foreground process has.
    proc = subprocess.Popen([*EXE, "arm-pid", "--out", str(out)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while not list(out.glob(".video.partial.mp4")) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert list(out.glob(".video.partial.mp4")), "the recorder never started"
    time.sleep(0.5)  # some frames in
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    assert proc.returncode == runner.EXIT_INTERRUPTED
    assert not (out / "video.mp4").exists()
    assert not list(out.glob(".*partial*"))
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True and metrics["success"] is False


@pytest.mark.parametrize("pyopengl_platform", [None, "egl"])
def test_missing_renderer_is_one_clear_line(tmp_path, pyopengl_platform):
    """MUJOCO_GL=osmesa without libOSMesa. From a plain shell (no PYOPENGL_PLATFORM) importing MuJoCo fails
    inside PyOpenGL: one line naming the backend and the package. With PYOPENGL_PLATFORM=egl inherited (a
    process that loaded MuJoCo's EGL first), MuJoCo loads without a renderer and the run stops at the video
    with the render error, which says --no-video would do."""
    import ctypes.util

    if ctypes.util.find_library("OSMesa"):
        pytest.skip("OSMesa is installed here, so rendering with it would succeed")
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    env["MUJOCO_GL"] = "osmesa"
    if pyopengl_platform:
        env["PYOPENGL_PLATFORM"] = pyopengl_platform
    proc = subprocess.run([*EXE, "arm-pid", "--out", str(tmp_path / "o")], capture_output=True, text=True,
                          env=env, timeout=120)
    if pyopengl_platform:
        assert_one_line_error(proc, "MUJOCO_GL=osmesa", "--no-video")
    else:
        assert_one_line_error(proc, "cannot load MuJoCo with MUJOCO_GL=osmesa", "libosmesa6")
    assert not (tmp_path / "o" / "video.mp4").exists()


def test_invalid_gl_backend_is_one_clear_line():
    env = {**os.environ, "MUJOCO_GL": "nonsense"}
    proc = subprocess.run([*EXE, "arm-pid"], capture_output=True, text=True, env=env, timeout=120)
    assert_one_line_error(proc, "cannot load MuJoCo", "MUJOCO_GL")
