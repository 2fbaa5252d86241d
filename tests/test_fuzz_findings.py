"""The classes the last fuzz of every key, flag, folder and signal found, each pinned by a test: a signal
honoured however it lands, no partial file after many, the encoder checked before the run, nothing of a
third party's around a one-line error, nothing made in a refused folder, a declared goal the run contradicts."""

import json
import logging
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from dezniro import cli, interrupts, runner
from dezniro.paths import SCENARIOS_DIR
from dezniro.sim import loop
from dezniro.sim.video import VideoConfig, VideoRecorder
from dezniro.tasks import load, task_of
from dezniro.tasks.base import build_run

EXE = [sys.executable, "-m", "dezniro.cli"]


def test_a_signal_whose_raise_is_dropped_inside_a_finaliser_still_stops_the_run(capsys):
    """Python drops an exception raised inside ``__del__`` (as inside logging's lock release or a weakref
    callback): the SIGTERM handler's KeyboardInterrupt is lost there, silently (nothing on stderr), but its note
    stops the run loop at its next health check."""

    class Finaliser:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.01)  # the handler runs here, inside __del__, and its raise is dropped

    sc = load("example-hold")
    built = build_run(task_of(sc), sc)
    with interrupts.handled():
        Finaliser()  # had its raise got out, the test would stop here
        assert interrupts.requested() and capsys.readouterr().err == ""
        with pytest.raises(KeyboardInterrupt):
            loop.run(built.episode, built.controller(), sc.seed)
        assert built.episode.tick < built.episode.n_ticks, "stopped, not run to the end"
    assert not interrupts.requested(), "forgotten once the command is over"
    assert signal.getsignal(signal.SIGTERM) is not interrupts.request, "the handlers before are back"


@pytest.mark.parametrize("gap_s", [0.0, 0.2])  # at once (inside the first's handling), and after it
def test_ctrl_c_twice_during_a_video_leaves_no_partial_file_and_says_one_thing(tmp_path, gap_s, recording_run):
    """The second Ctrl-C lands while the first is handled (the encoder stopped, the partial file removed):
    exit 130, no partial video, nothing of imageio's or ffmpeg's on the terminal."""
    out = tmp_path / "run"
    proc = recording_run(out, signal.SIGINT)
    proc.send_signal(signal.SIGINT)
    time.sleep(gap_s)
    proc.send_signal(signal.SIGINT)
    stdout, err = proc.communicate(timeout=60)
    assert proc.returncode == runner.EXIT_INTERRUPTED, err
    assert not list(out.glob(".*partial*")) and not (out / "video.mp4").exists()
    assert "frames" not in err and "ffmpeg" not in err.lower() and "Traceback" not in err, err
    assert json.loads((out / "metrics.json").read_text())["interrupted"] is True


def test_a_video_thrown_away_before_its_first_frame_logs_nothing(tmp_path, caplog):
    """Stopping the encoder of a video that is thrown away: the file is gone and imageio says nothing (closing
    a writer without frames logs "No frames have been written")."""
    sc = load("arm-pid")
    built = build_run(task_of(sc), sc)
    recorder = VideoRecorder(tmp_path / "video.mp4", VideoConfig(width=64, height=48, camera="overview"))
    built.episode.reset(0)
    recorder.reset(built.episode.model, built.episode.data, 1)
    with caplog.at_level(logging.DEBUG, logger="imageio_ffmpeg"):
        recorder.abort()
    assert not [r for r in caplog.records if r.name.startswith("imageio")]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("exe", ["/nonexistent/ffmpeg", "/etc/hostname"])
def test_an_encoder_that_is_not_there_is_refused_before_the_run(tmp_path, monkeypatch, capsys, exe):
    """IMAGEIO_FFMPEG_EXE naming no file, or a file that is not a program: exit 2 before anything runs, one
    line naming the encoder (it used to simulate the whole run, then blame the folder)."""
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", exe)
    start = time.perf_counter()
    assert cli.main(["arm-pid", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and exe in err[0] and "IMAGEIO_FFMPEG_EXE" in err[0] and "--no-video" in err[0], err
    assert "cannot write into" not in err[0], "the encoder's fault, not the folder's"
    assert not (tmp_path / "o").exists() and time.perf_counter() - start < 5.0


def test_a_refused_folder_is_left_as_it_was(tmp_path, capsys):
    """An existing folder with files, refused without --force: no lock file (nor anything else) is left in it."""
    out = tmp_path / "taken"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert cli.main(["arm-pid", "--no-video", "--out", str(out)]) == 2
    assert "already exists and is not empty" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    (out / "metrics.json").write_text("{}")  # a folder with a run: --force clears it and its lock stays its own
    assert cli.main(["arm-pid", "--no-video", "--out", str(out), "--force"]) == 0


def test_a_home_that_cannot_be_written_keeps_the_error_one_line(tmp_path):
    """A HOME that cannot be written (where a library would make its config or cache folder, and warn that it
    cannot) keeps an exit-2 message one line."""
    env = {k: v for k, v in os.environ.items() if k not in ("MPLCONFIGDIR", "XDG_CONFIG_HOME", "XDG_CACHE_HOME")}
    env["HOME"] = "/etc/hostname"  # a file: no folder can be made under it, even by root
    proc = subprocess.run([*EXE, "arm-pid", "--set", "duration_s=-1"], capture_output=True, text=True, env=env,
                          timeout=120, cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "key 'duration_s'" in lines[0], proc.stderr


def test_a_declared_goal_that_the_run_contradicts_fails_it(tmp_path):
    """``[goal] placements = 5`` while the brick is put down once: the run fails saying so, although no
    criterion names ``placements_as_planned``."""
    text = (SCENARIOS_DIR / "brick-pass.toml").read_text().replace("placements = 1", "placements = 5")
    assert "placements = 5" in text
    path = tmp_path / "five.toml"
    path.write_text(text)
    assert cli.main([str(path), "--no-video", "--out", str(tmp_path / "o")]) == 1
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["success"] is False and metrics["placements_as_planned"] is False
    assert metrics["reason"].startswith("goal.placements = 5, but the brick was put down 1 time(s)")
    shipped = json.loads(json.dumps(runner.run_task(task_of(load("brick-pass")), load("brick-pass"),
                                                    runner.HEADLESS).metrics))
    assert shipped["placements_as_planned"] is True and np.isfinite(shipped["brick_target_error_m"])


def test_a_full_disk_during_a_video_is_one_line_saying_so(tmp_path):
    """A 150 kB tmpfs (in the run's own mount namespace, so nothing stays mounted) fills while the video is
    recorded: exit 1, one line that says the disk is full (not the encoder's broken pipe), no ffmpeg output,
    nothing of the run kept."""
    if os.geteuid() != 0 or subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode != 0:
        pytest.skip("needs root and unshare to mount a small tmpfs for the run alone")
    disk = tmp_path / "disk"
    disk.mkdir()
    script = (f"mount -t tmpfs -o size=150k none {disk} && {sys.executable} -m dezniro.cli arm-pid --out {disk}/o; "
              f"code=$?; ls -A {disk}/o > {tmp_path}/left.txt; exit $code")
    proc = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no space left on the device" in lines[0], proc.stderr
    left = (tmp_path / "left.txt").read_text().split()
    assert left == [], f"nothing of the run kept, found {left}"
