"""Bad input and faults, one test per class of defect, table-driven over every scenario file and every key, so a
key added later is held to the same rules: one line naming the file and the key (exit 2), a physical range
with its unit for every number, no traceback; a fault during a run leaves nothing half-written."""

import dataclasses
import errno
import json
import os
import signal
import subprocess
import sys
import types
from typing import Literal, Union, get_args, get_origin, get_type_hints

import numpy as np
import pytest

from dezniro import cli, runner
from dezniro.errors import DezniroError, ScenarioError
from dezniro.scenario import scenario_files
from dezniro.scenario.schema import Common
from dezniro.tasks import TASKS, load

EXE = [sys.executable, "-m", "dezniro.cli"]
FILES = sorted(scenario_files().items())


# ---- every number has a physical range and a unit ----

def _leaves(tp):
    origin = get_origin(tp)
    if origin in (Union, types.UnionType) or origin is tuple:
        for arg in get_args(tp):
            if arg not in (type(None), Ellipsis):
                yield from _leaves(arg)
    elif origin is dict:
        yield from _leaves(get_args(tp)[1])
    elif origin is not Literal:
        yield tp


def _numeric_fields(cls, prefix, seen):
    if cls in seen:
        return
    seen.add(cls)
    hints = get_type_hints(cls)
    for f in dataclasses.fields(cls):
        for leaf in _leaves(hints[f.name]):
            if dataclasses.is_dataclass(leaf):
                yield from _numeric_fields(leaf, f"{prefix}{f.name}.", seen)
            elif leaf in (int, float):
                yield f"{prefix}{f.name}", leaf, f.metadata


def test_every_numeric_key_has_a_physical_range_and_a_unit():
    """Every int and float key of every task: a lower bound, an upper bound, and (for a float) its unit. The
    success criteria's bounds are the exception: they bound a metric, in the metric's unit."""
    missing = []
    for task in TASKS.values():
        for key, kind, meta in _numeric_fields(task.Params, f"[{task.name}] ", set()):
            if not (("min" in meta or "gt" in meta) and "max" in meta and (kind is int or "unit" in meta)):
                missing.append(key)
    for key, kind, meta in _numeric_fields(Common, "", set()):
        if not key.startswith("success.") and not (("min" in meta or "gt" in meta) and "max" in meta):
            missing.append(key)
    assert not missing, missing


def _numeric_leaves(node, path=()):
    """(override path, value) of every number in a scenario file's data."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _numeric_leaves(v, (*path, str(k)))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _numeric_leaves(v, (*path, str(i)))
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        yield path, node


def _expect_one_line(source, overrides, key_fragment):
    with pytest.raises(DezniroError) as info:
        load(str(source), overrides)
    message = str(info.value)
    assert "\n" not in message, message
    assert str(source) in message and key_fragment in message, (overrides, message)
    return message


@pytest.mark.parametrize("name, path", FILES)
def test_every_number_of_every_file_out_of_range_or_mistyped_is_one_line(name, path):
    """Each number of the file set beyond any range (±1e308), to an integer too large for a float (10**400),
    and to a string: one line naming the file and the key, and for a range, the range."""
    import tomllib

    data = tomllib.loads(path.read_text())
    leaves = list(_numeric_leaves(data))
    assert leaves
    for parts, _ in leaves:
        key = ".".join(parts)
        leaf = next(p for p in reversed(parts) if not p.isdigit())
        probes = ["1" + "0" * 400, '"seven"']
        if parts[0] not in ("success",):  # a criterion's bounds are a metric's, any finite number
            probes += ["1e308", "-1e308"]
        for value in probes:
            message = _expect_one_line(path, [f"{key}={value}"], leaf)
            if value in ("1e308", "-1e308") and "integer" not in message:
                assert "<=" in message or ">=" in message or ">" in message, message


def test_structure_that_is_not_a_scenario_is_one_line(tmp_path):
    deep = tmp_path / "deep.toml"
    deep.write_text('description = "x"\ntask = "plan"\nx = ' + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ScenarioError, match="nested too deeply"):
        load(str(deep))
    _expect_one_line(scenario_files()["arm-pid"], ['task=["arm-targets"]'], "task")
    _expect_one_line(scenario_files()["arm-pid"], ['name="../../outside"'], "name")


@pytest.mark.parametrize("override, key", [
    ("query.goal_m=[0.0, -6.0]", "query.goal_m"),  # the start itself
    ("query.start_m=[40.0, 0.0]", "query.start_m"),  # off the map
    ("waypoints.sets=[[[-30.0, 0.0]]]", "waypoints.sets[0][0]"),
])
def test_plan_points_off_the_map_or_the_goal_at_the_start(override, key):
    name = "plan-waypoints" if override.startswith("waypoints") else "plan-prm"
    message = _expect_one_line(scenario_files()[name], [override], key)
    assert "map" in message or "start" in message


def test_a_sweep_shorter_than_its_measurement_needs_is_refused():
    message = _expect_one_line(scenario_files()["arm-gain-sweep"], ["duration_s=0.1"], "duration_s")
    assert "settle" in message


# ---- maps in every format a person might save ----

@pytest.mark.parametrize("mode", ["1", "L", "I;16", "RGB", "RGBA", "LA", "P"])
def test_a_map_reads_the_same_in_every_image_format(tmp_path, mode):
    from pathlib import Path

    from PIL import Image

    from dezniro.paths import ASSETS_DIR
    from dezniro.plan.grid import load_map

    source = ASSETS_DIR / "maps" / "denir_map.png"
    reference = load_map(source, 0.0625, (-10.1, -10.1)).occupied
    grey = Image.open(source).convert("L")
    copy = Path(tmp_path) / f"map-{mode.replace(';', '')}.png"
    if mode == "I;16":
        Image.fromarray(np.asarray(grey).astype(np.uint16) * 257).save(copy)
    else:
        grey.convert(mode).save(copy)
    assert np.array_equal(load_map(copy, 0.0625, (-10.1, -10.1)).occupied, reference)


def test_an_unreadable_map_is_one_line(tmp_path):
    bad = tmp_path / "map.png"
    bad.write_text("not an image")
    _expect_one_line(scenario_files()["plan-prm"], [f'map.image="{bad}"'], "map.image")


# ---- the command line ----

def run_cli(*args, timeout=300, **kw):
    return subprocess.run([*EXE, *args], capture_output=True, text=True, timeout=timeout, **kw)


@pytest.mark.parametrize("args, fragment", [
    (["arm-pid", "--seed", "x"], "--seed"),
    (["arm-pid", "--jobs", "-1"], "--jobs"),
    (["arm-pid", "--no-such-flag"], "--no-such-flag"),
])
def test_a_bad_flag_is_one_line(args, fragment, tmp_path):
    proc = run_cli(*args, "--no-video", "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], proc.stderr


def test_an_unknown_camera_is_refused_before_any_folder_is_made(tmp_path):
    out = tmp_path / "sweep"
    assert cli.main(["arm-gain-sweep", "--set", "video.camera=nope", "--out", str(out)]) == 2
    assert not out.exists()


def test_a_missing_video_encoder_is_one_line(tmp_path, monkeypatch, capsys):
    import imageio_ffmpeg

    def missing():
        raise RuntimeError("No ffmpeg exe could be found.\nInstall ffmpeg on your system.")

    monkeypatch.setattr(imageio_ffmpeg, "get_ffmpeg_exe", missing)
    assert cli.main(["arm-pid", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--no-video" in err[0] and "ffmpeg" in err[0]
    assert not (tmp_path / "o").exists()


def test_a_stale_display_variable_falls_back_to_off_screen_rendering(monkeypatch):
    from dezniro import gl

    monkeypatch.setenv("DISPLAY", ":97")  # no X server has that socket
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert not os.path.exists("/tmp/.X11-unix/X97")
    assert not gl.display_reachable() and gl.choose_backend() in ("egl", "osmesa")
    monkeypatch.setenv("DISPLAY", "otherhost:0")  # remote: only connecting would tell; trusted
    assert gl.display_reachable()


# ---- output folders ----

def test_force_replaces_the_previous_run_and_never_clears_a_folder_that_is_not_a_run(tmp_path):
    out = tmp_path / "run"
    assert cli.main(["plan-prm", "--out", str(out), "--no-video"]) == 0
    plan_files = {p.name for p in out.iterdir()}
    assert "path.csv" in plan_files
    assert cli.main(["arm-pid", "--out", str(out), "--no-video", "--force"]) == 0
    left = {p.name for p in out.iterdir()}
    assert "path.csv" not in left and "trajectory.npz" in left  # none of plan-prm's outputs beside arm-pid's
    assert json.loads((out / "metrics.json").read_text())["scenario"] == "arm-pid"
    other = tmp_path / "notes"
    other.mkdir()
    (other / "precious.txt").write_text("keep")
    assert cli.main(["arm-pid", "--out", str(other), "--no-video", "--force"]) == 2
    assert (other / "precious.txt").read_text() == "keep"


def test_two_runs_at_once_with_the_default_folder_get_two_folders(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    procs = [subprocess.Popen([*EXE, "plan-waypoints", "--no-video"], cwd=tmp_path, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(2)]
    assert [p.wait(timeout=300) for p in procs] == [0, 0]
    folders = [p for p in (tmp_path / "runs").iterdir() if p.is_dir()]
    assert len(folders) == 2 and all((f / "metrics.json").is_file() for f in folders)


# ---- faults during a run: nothing half-written, one line, exit 1 ----

def _no_run_left(out):
    return not out.exists() or {p.name for p in out.iterdir()} <= {runner.LOCK_FILE}


def test_a_full_disk_while_the_results_are_written_keeps_nothing(tmp_path, monkeypatch, capsys):
    def full(path, arrays):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(runner, "write_npz_atomic", full)
    out = tmp_path / "o"
    assert cli.main(["arm-pid", "--out", str(out), "--no-video"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "No space left on device" in err[0] and "nothing of the run was kept" in err[0]
    assert _no_run_left(out)


def test_a_full_disk_while_a_plot_is_written_keeps_nothing(tmp_path, monkeypatch, capsys):
    """The plots written before the disk filled included (a plot left behind was the defect)."""
    from dezniro import svg

    real = svg.write_text_atomic
    written = []

    def one_then_full(path, text):
        if written:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        real(path, text)  # the first plot is complete, then the disk fills
        written.append(path)

    monkeypatch.setattr(svg, "write_text_atomic", one_then_full)
    out = tmp_path / "o"
    assert cli.main(["arm-pid", "--out", str(out), "--no-video"]) == 1
    assert "No space left on device" in capsys.readouterr().err
    assert written and _no_run_left(out)


def test_the_folder_deleted_mid_run_is_one_line(tmp_path, monkeypatch, capsys):
    import shutil

    from dezniro.tasks.arm import ArmTargetsTask

    real = ArmTargetsTask.write_files

    def files_then_vanish(self, params, out_dir, outcome):  # the run has simulated; its folder goes
        files = real(self, params, out_dir, outcome)
        shutil.rmtree(out_dir)
        return files

    monkeypatch.setattr(ArmTargetsTask, "write_files", files_then_vanish)
    assert cli.main(["arm-pid", "--out", str(tmp_path / "o"), "--no-video"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot write" in err[0]


def test_ctrl_c_while_the_trajectory_is_written_leaves_complete_results_that_say_interrupted(tmp_path, monkeypatch):
    real = runner.write_npz_atomic

    def interrupted_midway(path, arrays):
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C lands while the trajectory is being written
        real(path, arrays)

    monkeypatch.setattr(runner, "write_npz_atomic", interrupted_midway)
    out = tmp_path / "o"
    # As a terminal's foreground process has it (a background job of a shell without job control, as CI may
    # start us, has SIGINT ignored, and then Ctrl-C rightly does nothing).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        code = cli.main(["arm-pid", "--out", str(out), "--no-video"])
    finally:
        signal.signal(signal.SIGINT, previous)
    assert code == runner.EXIT_INTERRUPTED
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True and metrics["success"] is False
    assert "Ctrl-C" in metrics["reason"]
    trajectory = np.load(out / "trajectory.npz")  # complete: it loads, every tick there
    assert len(trajectory["time"]) == round(12.0 / 0.002) + 1
    assert (out / "run.json").is_file() and not list(out.glob(".*partial*"))


def test_sigterm_mid_run_is_handled_as_ctrl_c(tmp_path, recording_run):
    out = tmp_path / "run"
    proc = recording_run(out, signal.SIGTERM)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == runner.EXIT_INTERRUPTED, err
    assert "Traceback" not in err
    assert not list(out.glob(".*partial*")) and not (out / "video.mp4").exists()
    assert json.loads((out / "metrics.json").read_text())["interrupted"] is True


def test_mink_without_a_solution_is_an_unreachable_pose(monkeypatch):
    import mink

    monkeypatch.setenv("DEZNIRO_CACHE_DIR", "off")  # mink itself must be asked, not a plan kept before
    from dezniro.errors import UnreachablePose

    def infeasible(*args, **kwargs):
        raise mink.NoSolutionFound("daqp")

    monkeypatch.setattr(mink, "solve_ik", infeasible)
    sc = load("pick-place")
    from dezniro.tasks.manipulate import ManipulateTask

    with pytest.raises(UnreachablePose, match="no solution"):
        ManipulateTask().build(sc)


def test_a_folder_that_cannot_be_made_is_one_line_naming_it(capsys):
    assert cli.main(["arm-pid", "--out", "/proc/dezniro-cannot-be-here", "--no-video"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "/proc/dezniro-cannot-be-here" in err[0]


def test_the_video_encoder_killed_mid_run_keeps_nothing(tmp_path, monkeypatch, capsys):
    import imageio_ffmpeg

    real = imageio_ffmpeg.write_frames

    def dies_after_a_frame(path, *args, **kwargs):
        writer = real(path, *args, **kwargs)
        writer.send(None)

        def frames():
            yield
            yield
            raise BrokenPipeError(errno.EPIPE, "Broken pipe\n\nFFMPEG COMMAND:\nffmpeg -y ...")

        fake = frames()
        next(fake)
        writer.close()
        return fake

    monkeypatch.setattr(imageio_ffmpeg, "write_frames", dies_after_a_frame)
    out = tmp_path / "o"
    assert cli.main(["arm-pid", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Broken pipe" in err[0]
    assert _no_run_left(out)


@pytest.mark.parametrize("command, module, args", [
    ("run-scenario", "dezniro.cli", ["arm-step"]),
    ("run-sweep", "dezniro.campaign.cli", ["arm-pid", "--seeds", "0..1"]),
    ("run-tune", "dezniro.campaign.cli", ["arm-step-itae"]),
])
@pytest.mark.parametrize("after", ["command", "mujoco._structs", "OpenGL.platform"])
def test_ctrl_c_during_start_up_is_one_line_for_every_command(tmp_path, command, module, args, after):
    """While Python loads the command, MuJoCo and OpenGL (a Ctrl-C inside their ctypes calls became other
    errors, or a traceback): exit 130, one line, no traceback. The Ctrl-C is sent when the child reports (through
    Python's import-time profile on its stderr) that it has imported ``after``, so the test hits the same phase of
    start-up however loaded the machine is; "command" is the command's own module, the first thing the entry
    point imports."""
    exe = os.path.join(os.path.dirname(sys.executable), command)
    trigger = module if after == "command" else after
    proc = subprocess.Popen([exe, *args, "--out", str(tmp_path / "o")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPROFILEIMPORTTIME": "1"},
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert proc.stderr is not None
    said = []
    for line in proc.stderr:
        if not line.startswith("import time:"):
            said.append(line)
        elif line.split("|")[-1].strip() == trigger:
            proc.send_signal(signal.SIGINT)
            break
    else:
        pytest.fail(f"{command} never imported {trigger}: {''.join(said)}")
    _, rest = proc.communicate(timeout=120)
    err = "".join(said) + "".join(line + "\n" for line in rest.splitlines() if not line.startswith("import time:"))
    assert proc.returncode == 130, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def test_a_trajectory_file_reads_back_every_array_and_stores_only_what_deflate_cannot_shrink(tmp_path):
    """write_npz_atomic: numpy.load gives back every array (names, dtypes, shapes, bytes, an object array too);
    noise is stored as it is, a repetitive array deflated, so the file is never much larger than its arrays'
    bytes and the repetitive one costs a small fraction of its own; a failed write leaves no file."""
    import zipfile

    from dezniro.io import write_npz_atomic

    rng = np.random.default_rng(8)
    arrays = {"noise": rng.normal(size=(4000, 24)), "steps": np.repeat(np.arange(40.0), 2000).reshape(-1, 20),
              "contacts/a_b": np.zeros(4000, dtype=np.int32), "names": np.array(["a", None], dtype=object),
              "empty": np.zeros((0, 3))}
    path = tmp_path / "trajectory.npz"
    write_npz_atomic(path, arrays)
    with np.load(path, allow_pickle=True) as back:
        assert sorted(back.files) == sorted(arrays)
        for k, a in arrays.items():
            assert back[k].dtype == a.dtype and back[k].shape == a.shape
            assert back[k].tolist() == a.tolist()
    entries = {i.filename: i for i in zipfile.ZipFile(path).infolist()}
    assert entries["noise.npy"].compress_type == zipfile.ZIP_STORED
    assert entries["steps.npy"].compress_size < 0.05 * arrays["steps"].nbytes
    assert path.stat().st_size < 1.01 * sum(a.nbytes for a in arrays.values()) + 4096
    unpicklable = np.empty(1, dtype=object)
    unpicklable[0] = lambda: None  # fails halfway through the archive, after "x" is written
    with pytest.raises(Exception, match="pickle"):
        write_npz_atomic(tmp_path / "bad.npz", {"x": np.zeros(3), "y": unpicklable})
    assert not list(tmp_path.glob("bad.npz*")) and not list(tmp_path.glob(".bad.npz*"))
