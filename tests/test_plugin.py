"""Your own controller in any scenario (dezniro.control.plugin): from a file through ``--controller`` and
``[controllers]``, an instance through the Python API; judged exactly as the task's own; faults in the user's
code reported as the user's; what the task hands the controller checked against independent oracles."""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import mujoco
import numpy as np
import pytest

import dezniro
from dezniro import cli
from dezniro.control.plugin import ControllerRaised, GripperReference, HandPose, JointReference, PathReference
from dezniro.errors import ControllerFailed, ScenarioError
from dezniro.paths import SCENARIOS_DIR
from dezniro.tasks import load, task_of
from dezniro.tasks.base import build_run

# Written as someone outside the project would, from the lab sheet and MuJoCo's documentation: nothing of
# dezniro's is imported.
USER_PID = '''
import numpy as np


class MyPid:
    """tau = Kp e + Ki integral(e) + Kd de/dt on each joint, clipped to the motors."""

    def __init__(self):
        self.kp = np.array([500.0, 500.0, 500.0])
        self.ki = np.zeros(3)
        self.kd = np.array([750.0, 750.0, 750.0])

    def reset(self, model, data, task):
        self.task = task
        self.qadr = [model.jnt_qposadr[model.joint(j).id] for j in task.joints]
        self.dadr = [model.jnt_dofadr[model.joint(j).id] for j in task.joints]
        self.lo = np.array([a.ctrlrange[0] for a in task.actuators])
        self.hi = np.array([a.ctrlrange[1] for a in task.actuators])
        self.integral = np.zeros(len(task.joints))

    def __call__(self, data):
        q_ref, qd_ref, _ = self.task.reference(data.time)
        error = q_ref - data.qpos[self.qadr]
        self.integral += error * self.task.dt
        tau = self.kp * error + self.ki * self.integral + self.kd * (qd_ref - data.qvel[self.dadr])
        return np.clip(tau, self.lo, self.hi)
'''

USER_TWIST = '''
import mujoco
import numpy as np


class MyTwist:
    """Resolved rate: the twist to the reference pose one period ahead, through the damped pseudoinverse."""

    def reset(self, model, data, task):
        self.model, self.task = model, task
        self.site = model.site(task.group.split("_")[0] + "/tcp").id
        self.dofs = [model.jnt_dofadr[model.joint(j).id] for j in task.joints]
        self.speed = np.array([a.ctrlrange[1] for a in task.actuators])
        self.jp, self.jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))

    def __call__(self, data):
        dt = self.task.dt
        p_des, quat_des = self.task.reference(data.time + dt)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, data.site_xmat[self.site])
        turn = np.zeros(3)
        mujoco.mju_subQuat(turn, quat_des, quat)              # in the hand's frame
        turn = data.site_xmat[self.site].reshape(3, 3) @ turn  # in the world's
        twist = np.concatenate([(p_des - data.site_xpos[self.site]) / dt, turn / dt])
        mujoco.mj_jacSite(self.model, data, self.jp, self.jr, self.site)
        j = np.vstack([self.jp, self.jr])[:, self.dofs]
        qd = j.T @ np.linalg.solve(j @ j.T + 1e-4 * np.eye(6), twist)
        return qd / max(1.0, float(np.max(np.abs(qd) / self.speed)))
'''

FAULTS = '''
import numpy as np


def deep(t):
    return 1.0 / 0.0 if t >= 0.5 else 0.0


class Raises:
    def reset(self, model, data, task):
        pass

    def __call__(self, data):
        deep(data.time)
        return np.zeros(3)


class WrongShape:
    def reset(self, model, data, task):
        pass

    def __call__(self, data):
        return np.zeros(2)


class Nan:
    def reset(self, model, data, task):
        pass

    def __call__(self, data):
        return np.array([0.0, np.nan, 0.0]) if data.time >= 0.1 else np.zeros(3)


class NoCall:
    def reset(self, model, data, task):
        pass


class Recorder:
    """Keeps what reset was handed, for the test to read; holds still on the motors."""
    seen = []

    def reset(self, model, data, task):
        Recorder.seen.append(task)
        self.n = len(task.actuators)

    def __call__(self, data):
        return np.zeros(self.n)
'''


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


def scenario_with(folder: Path, shipped: str, controllers: dict[str, str]) -> Path:
    """The shipped scenario with a ``[controllers]`` table, as a file in ``folder``."""
    lines = "".join(f'{g} = "{v}"\n' for g, v in controllers.items())
    path = folder / f"{shipped}.toml"
    path.write_text((SCENARIOS_DIR / f"{shipped}.toml").read_text() + f"\n[controllers]\n{lines}")
    return path


def metrics_of(folder: Path) -> dict:
    return json.loads((folder / "metrics.json").read_text())


@pytest.mark.parametrize("shipped, group, text, cls", [
    ("arm-pid", "arm", USER_PID, "MyPid"),
    ("velocity-circle", "left_arm", USER_TWIST, "MyTwist"),
])
def test_a_controller_written_outside_the_project_passes_through_the_flag_and_the_file(
        tmp_path, monkeypatch, shipped, group, text, cls):
    """The same verdict as the task's own controller, whether named by --controller (relative to the current
    folder) or by [controllers] (relative to the scenario file); run.json names the file, class and hash."""
    user = tmp_path / "mine"
    user.mkdir()
    write(user, "ctl.py", text)
    monkeypatch.chdir(user)
    assert cli.main([shipped, "--no-video", "--controller", f"{group}=ctl.py:{cls}", "--out",
                     str(tmp_path / "flag")]) == 0
    elsewhere = tmp_path / "files"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert cli.main([str(scenario_with(user, shipped, {group: f"ctl.py:{cls}"})), "--no-video", "--out",
                     str(tmp_path / "file")]) == 0
    ours = dezniro.run(shipped)
    for out in ("flag", "file"):
        m = metrics_of(tmp_path / out)
        assert m["success"] is True
        first = ours.flat[load(shipped).common.success[0].metric]
        assert m[load(shipped).common.success[0].metric] == pytest.approx(first, rel=0.1, abs=1e-4)
        record = json.loads((tmp_path / out / "run.json").read_text())["controllers"][group]
        assert record["file"] == str(user / "ctl.py") and record["class"] == cls
        assert record["sha256"] == __import__("hashlib").sha256((user / "ctl.py").read_bytes()).hexdigest()


def test_the_flag_overrides_the_files_controller_and_hold_holds(tmp_path, monkeypatch):
    """--controller arm=hold replaces the file's PID: the arm, holding its start on the motors, reaches no
    target (the verdict flips), and run.json says hold."""
    write(tmp_path, "ctl.py", USER_PID)
    path = scenario_with(tmp_path, "arm-pid", {"arm": "ctl.py:MyPid"})
    monkeypatch.chdir(tmp_path)
    assert cli.main([str(path), "--no-video", "--controller", "arm=hold", "--out", str(tmp_path / "o")]) == 1
    assert metrics_of(tmp_path / "o")["max_target_error_m"] > 0.5
    assert json.loads((tmp_path / "o" / "run.json").read_text())["controllers"] == {"arm": "hold"}


def test_a_controller_that_raises_shows_the_users_frames_and_the_folder_says_when(tmp_path, monkeypatch, capsys):
    write(tmp_path, "faults.py", FAULTS)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["arm-pid", "--no-video", "--controller", "arm=faults.py:Raises", "--out",
                     str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "in deep" in err and "ZeroDivisionError" in err
    assert str(tmp_path / "faults.py") in err and "dezniro/" not in err, "only the user's frames"
    m = metrics_of(tmp_path / "o")
    assert m["success"] is False and m["controller_failed"] == "arm" and m["controller_failed_at_s"] == 0.5
    assert "ZeroDivisionError" in m["reason"]
    assert {p.name for p in (tmp_path / "o").iterdir()} >= {"metrics.json", "run.json", "report.html"}
    assert not [p for p in (tmp_path / "o").iterdir() if ".partial" in p.name or p.name.endswith(".tmp")]


@pytest.mark.parametrize("cls, expected", [
    ("WrongShape", "the arm controller (WrongShape) at tick 1 (t = 0.000 s) returned shape (2,), expected 3 numbers"),
    ("Nan", "the arm controller (Nan) at tick 51 (t = 0.100 s) returned a non-finite command for q1"),
])
def test_a_bad_command_is_one_line_naming_the_group_and_the_tick(tmp_path, monkeypatch, capsys, cls, expected):
    write(tmp_path, "faults.py", FAULTS)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["arm-pid", "--no-video", "--controller", f"arm=faults.py:{cls}", "--out",
                     str(tmp_path / "o")]) == 1
    captured = capsys.readouterr()
    assert expected in captured.out and captured.err == ""
    assert expected in metrics_of(tmp_path / "o")["reason"]


@pytest.mark.parametrize("flag, expected", [
    ("arm=missing.py:X", "--controller arm=missing.py:X: cannot read the controller file"),
    ("arm=faults.py:Nope", "has no class 'Nope'; its classes: Nan, NoCall, Raises, Recorder, WrongShape"),
    ("arm=faults.py:NoCall", "class NoCall in"),
    ("arm=broken.py:X", "broken.py does not import (line 2): NameError"),
    ("arm=faults", "--controller arm=faults: expected GROUP=path/to/file.py:ClassName or GROUP=hold"),
    ("leg=faults.py:Raises", "key 'controllers.leg': no such actuator group; valid: arm"),
])
def test_a_controller_that_cannot_be_found_is_refused_before_anything_runs(tmp_path, monkeypatch, capsys, flag,
                                                                          expected):
    write(tmp_path, "faults.py", FAULTS)
    write(tmp_path, "broken.py", "import numpy\nundefined_name\n")
    monkeypatch.chdir(tmp_path)
    assert cli.main(["arm-pid", "--no-video", "--controller", flag, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0], err
    assert not (tmp_path / "o").exists()


def test_a_bad_controllers_key_in_the_file_names_the_key(tmp_path):
    path = scenario_with(tmp_path, "arm-pid", {"arm": "ctl.py:MyPid"})
    with pytest.raises(ScenarioError, match=r"key 'controllers.arm': cannot read the controller file"):
        build_run(task_of(load(str(path))), load(str(path)))
    path.write_text(path.read_text().replace('"ctl.py:MyPid"', '"ctl:MyPid"'))
    with pytest.raises(ScenarioError, match=r"key 'controllers.arm': expected 'hold' or 'path/to/file.py:ClassName'"):
        load(str(path))


def _handed(tmp_path, shipped, group, overrides=()):
    write(tmp_path, "faults.py", FAULTS)
    path = scenario_with(tmp_path, shipped, {group: "faults.py:Recorder"})
    sc = load(str(path), overrides)
    built = build_run(task_of(sc), sc)
    controller = built.controller()
    built.episode.reset(sc.seed)
    controller.reset(built.episode.model, built.episode.data)
    recorder = built.controllers[group].user
    return sc, built, type(recorder).seen[-1]


def test_the_arm_task_hands_the_ik_reference_and_the_files_gains(tmp_path):
    """The joint reference ends in the IK solution of the last target (MuJoCo's forward kinematics of it puts
    the tip on the target), starts at the home pose, and the settings are the file's gains."""
    sc, built, task = _handed(tmp_path, "arm-pid", "arm")
    assert task.joints == ("q0", "q1", "q2") and [a.kind for a in task.actuators] == ["motor"] * 3
    assert task.dt == sc.params.control_dt_s and task.settings.kp == (500.0, 500.0, 500.0)
    end = task.reference(sc.params.duration_s)
    assert isinstance(end, JointReference)
    model, scratch = built.episode.model, mujoco.MjData(built.episode.model)
    scratch.qpos[:] = end.q
    mujoco.mj_kinematics(model, scratch)
    np.testing.assert_allclose(scratch.site("ee").xpos, sc.params.targets.xyz_m[-1], atol=1e-6)
    np.testing.assert_allclose(end.qd, 0.0, atol=1e-12)
    np.testing.assert_allclose(task.reference(0.0).q, built.episode.data.qpos, atol=1e-12)


def test_the_velocity_task_hands_the_hand_pose_from_where_the_hand_is(tmp_path):
    """At t = 0 the reference is the hand's own pose (MuJoCo's forward kinematics of the start); at the end
    of the circle, a point of the circle."""
    sc, built, task = _handed(tmp_path, "velocity-circle", "left_arm")
    data = built.episode.data
    start = task.reference(0.0)
    assert isinstance(start, HandPose)
    site = built.episode.model.site("left/tcp").id
    np.testing.assert_allclose(start.position, data.site_xpos[site], atol=1e-9)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, data.site_xmat[site])
    assert abs(abs(float(np.dot(start.quaternion, quat))) - 1.0) < 1e-9
    r = sc.params.reference
    end = task.reference(sc.params.duration_s).position
    assert np.linalg.norm(end[:2] - np.array(r.xyz_m[:2])) == pytest.approx(r.radius_m, abs=1e-6)
    assert [a.kind for a in task.actuators] == ["velocity"] * 7 and task.settings.epsilon == 1e-10


def test_the_torque_and_sequence_tasks_hand_their_stages(tmp_path):
    """The wipe's arm gets the force stage of its file (phases and gains as written), its gripper the finger
    target; the brick pass's arms their step timelines (at rest at the start: where the arm is)."""
    sc, built, task = _handed(tmp_path, "table-wipe", "left_arm", ["force.law='python'"])  # the seven motors
    assert task.settings.phases == sc.params.force.phases and task.settings.gains == sc.params.force.gains
    assert task.settings.start_s > 0 and [a.kind for a in task.actuators] == ["motor"] * 7
    assert isinstance(task.reference(0.0), JointReference)
    sc, built, task = _handed(tmp_path, "brick-pass", "right_gripper")
    assert isinstance(task.reference(0.0), GripperReference)
    sc, built, task = _handed(tmp_path, "brick-pass", "left_arm")
    q0 = task.reference(0.0)
    idx = [built.episode.model.jnt_qposadr[built.episode.model.joint(j).id] for j in task.joints]
    np.testing.assert_allclose(q0.q, built.episode.data.qpos[idx], atol=1e-9)
    np.testing.assert_allclose(q0.qd, 0.0, atol=1e-12)


def test_the_drive_task_hands_the_planned_path(tmp_path):
    sc, built, task = _handed(tmp_path, "drive-prm", "base")
    path = task.reference(0.0)
    assert isinstance(path, PathReference)
    np.testing.assert_array_equal(path.path_m, np.asarray(built.state.plan.path, dtype=float))
    base = built.episode.data.joint("base/root").qpos  # the base starts on the path's first point
    np.testing.assert_allclose(path.path_m[0], base[:2], atol=1e-9)


def test_the_api_runs_an_instance_and_raises_the_users_fault(tmp_path):
    """``dezniro.run`` with an instance: the same metrics as from the file; a controller that raises is a
    ControllerRaised with the user's frames (no exit code, no folder)."""
    sys.path.insert(0, str(tmp_path))
    try:
        write(tmp_path, "ctl_api.py", USER_PID)
        write(tmp_path, "faults_api.py", FAULTS)
        import ctl_api
        import faults_api
        result = dezniro.run("arm-pid", controllers={"arm": ctl_api.MyPid()})
        assert result.success and result.folder is None and result.metrics.max_target_error_m < 0.05
        assert result.trajectory["qpos"].shape[1] == 3
        with pytest.raises(ControllerRaised) as raised:
            dezniro.run("arm-pid", controllers={"arm": faults_api.Raises()})
        assert isinstance(raised.value.__cause__, ZeroDivisionError) and "in deep" in raised.value.traceback
        with pytest.raises(ControllerFailed, match="returned shape"):
            dezniro.run("arm-pid", controllers={"arm": faults_api.WrongShape()})
        with pytest.raises(ScenarioError, match=r"controllers\['arm'\]: NoCall has no reset"):
            dezniro.run("arm-pid", controllers={"arm": faults_api.NoCall()})
    finally:
        sys.path.remove(str(tmp_path))


def test_the_api_from_a_fresh_interpreter_in_another_folder_writes_nothing(tmp_path):
    code = ("import dezniro\nr = dezniro.run('arm-pid')\n"
            "print(r.success, r.folder, round(r.metrics.max_target_error_m, 4), type(dezniro.load('arm-pid')).__name__)")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["True", "None", "0.042", "Scenario"]
    assert list(tmp_path.iterdir()) == []


def test_the_readmes_api_example_runs_as_written(capsys):
    """The README's Python API example, executed as it stands: what it prints is what it says."""
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    section = readme.split("## The Python API", 1)[1]
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    exec(compile(code, "README.md", "exec"), {"__name__": "readme_example"})
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "True None" and lines[1] == "0.042 m" and lines[2].startswith("(6001, 3)")
    assert lines[3].startswith("True worst held error")


def test_the_python_api_refuses_a_taken_folder_saying_what_to_do(tmp_path):
    """dezniro.run(..., out=folder) into a folder with files: an OutputError that names the folder and asks
    for another (the API has no --force), the folder left as it was."""
    from dezniro.errors import OutputError

    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="give another out folder") as err:
        dezniro.run("arm-pid", out=tmp_path)
    assert str(tmp_path) in str(err.value) and "--force" not in str(err.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]
