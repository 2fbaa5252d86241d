"""The viewer: live runs and replays shown on a screen that only ever receives copies of logged or simulated
states; MuJoCo Studio's web viewer on the loopback address by default; bad input refused in one line."""

from __future__ import annotations

import fcntl
import json
import multiprocessing
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import imageio.v3 as iio
import mujoco
import numpy as np
import pytest
from browser import Browser, chromium_path
from websockets.sync.client import connect

from dezniro import runner
from dezniro.tasks import load, simulated
from dezniro.tasks.base import HEADLESS, RunContext, simulate
from dezniro.viewer import studio
from dezniro.viewer.live import LiveView
from dezniro.viewer.replay import Player, ReplayError, load_log, play
from dezniro.viewer.screen import LOOPBACK, ViewerError, WebScreen, check_address, viewer_copy

BIN = Path(sys.executable).parent


class FakeScreen:
    """A screen that remembers every qpos it was shown; pause, speed and seeks are set by the test."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model, self.data = viewer_copy(model)
        self.url = None
        self.shown: list[np.ndarray] = []
        self.pause_for = 0  # show() calls to stay paused for
        self.speed_value = 1e6  # effectively unpaced
        self.seeks: list[int] = []
        self.timelines: list[tuple[int, int]] = []
        self.stop_after: int | None = None

    def show(self) -> None:
        self.shown.append(self.data.qpos.copy())
        if self.pause_for:
            self.pause_for -= 1

    def running(self) -> bool:
        return self.stop_after is None or len(self.shown) < self.stop_after

    def paused(self) -> bool:
        return self.pause_for > 0

    def speed(self) -> float:
        return self.speed_value

    def take_seek(self) -> int | None:
        return self.seeks.pop(0) if self.seeks else None

    def timeline(self, size: int, index: int, head_time_s: float, tail_time_s: float) -> None:
        self.timelines.append((size, index))

    def close(self) -> None:
        pass


@pytest.fixture(scope="session")  # built once a worker: xdist interleaves modules
def run_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished arm-pid run (no video): scene.mjb and trajectory.npz to replay."""
    out = tmp_path_factory.mktemp("arm-pid")
    runner.execute(load("arm-pid"), out, video=False)
    return out


def machine_addresses() -> list[str]:
    """Every non-loopback IP address of this machine's interfaces (IPv4 by ioctl, IPv6 from /proc)."""
    found = []
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for _, name in socket.if_nameindex():
        try:
            packed = fcntl.ioctl(probe.fileno(), 0x8915, struct.pack("256s", name.encode()[:15]))  # SIOCGIFADDR
        except OSError:
            continue
        found.append(socket.inet_ntoa(packed[20:24]))
    probe.close()
    try:
        for line in Path("/proc/net/if_inet6").read_text().splitlines():
            hexaddr, _, _, _, _, ifname = line.split()
            addr = socket.inet_ntop(socket.AF_INET6, bytes.fromhex(hexaddr))
            found.append(f"{addr}%{ifname}" if addr.startswith("fe80") else addr)
    except OSError:
        pass
    return [a for a in found if not (a.startswith("127.") or a == "::1")]


def closes(port: int, within_s: float = 10.0) -> bool:
    """True once nothing listens on the loopback ``port`` any more, waiting up to ``within_s`` for it: a
    stopped viewer's process has exited, and on a loaded machine the socket it held takes a moment to close."""
    deadline = time.monotonic() + within_s
    while reachable(LOOPBACK, port):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.1)
    return True


def reachable(host: str, port: int) -> bool:
    info = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
    with socket.socket(info[0], socket.SOCK_STREAM) as s:
        s.settimeout(2)
        try:
            s.connect(info[4])
        except OSError:
            return False
    return True


def payloads(port: int, count: int, host: str = LOOPBACK, timeout_s: float = 20.0) -> list[bytes]:
    """``count`` binary state payloads from the web viewer's /state stream, acknowledged as its client does."""
    got: list[bytes] = []
    deadline = time.monotonic() + timeout_s
    with connect(f"ws://{host}:{port}/state", open_timeout=10, max_size=None) as ws:
        while len(got) < count and time.monotonic() < deadline:
            msg = ws.recv(timeout=timeout_s)
            if isinstance(msg, bytes):
                got.append(msg)
                ws.send("state_ack")  # as the browser acknowledges each payload
    return got


def logged_states(run_dir: Path) -> np.ndarray:
    """Each logged tick's (time, qpos, qvel): contiguous, in this order, in MuJoCo's integration state."""
    with np.load(run_dir / "trajectory.npz") as z:
        return np.hstack([z["time"][:, None], z["qpos"], z["qvel"]])


def logged_frames_in(payload: bytes, states: np.ndarray) -> list[int]:
    """The logged ticks whose time, qpos and qvel appear, byte for byte, in a state payload."""
    return [k for k in range(len(states)) if states[k].tobytes() in payload]


def in_fresh_process(fn, *args):
    """Run ``fn(*args)`` in a fresh interpreter: MuJoCo Studio 4.0.1 keeps state across web viewers in one
    process (here a third viewer opened after two were closed crashed it, and a closed one stayed reachable),
    while each of our commands opens one. An assertion inside ``fn`` fails the test as usual."""
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        return pool.apply(fn, args)


# --- addresses ------------------------------------------------------------------------------------------------


def test_addresses_are_checked_before_anything_starts():
    check_address(LOOPBACK, 0)
    with pytest.raises(ViewerError, match="expected an IP address of this machine"):
        check_address("localhost-ish", 0)
    with pytest.raises(ViewerError, match="not an address of this machine"):
        check_address("203.0.113.7", 0)  # TEST-NET-3: never assigned to a machine
    with pytest.raises(ViewerError, match="expected 0 .* to 65535"):
        check_address(LOOPBACK, 70000)
    with socket.socket() as busy:
        busy.bind((LOOPBACK, 0))
        busy.listen(1)
        with pytest.raises(ViewerError, match="already in use"):
            check_address(LOOPBACK, busy.getsockname()[1])


# --- the player and the live view, on a screen that records --------------------------------------------------


def test_player_plays_at_the_rate_pauses_at_the_end_and_seeks():
    t = np.arange(0.0, 1.001, 0.01)
    p = Player(t, rate=2.0)
    assert p.advance(0.1) == 20, "0.1 s of wall time at 2x is 0.2 s of the log"
    assert p.advance(0.1, speed=0.5) == 30, "the viewer's speed multiplies the rate"
    p.advance(10.0)
    assert p.frame == 100 and p.ended
    assert p.seek(-5) == 0 and p.seek(500) == 100 and p.seek(42) == 42 and not p.ended
    looped = Player(t, loop=True)
    looped.advance(1.25)
    assert looped.frame == 25 and not looped.ended


def test_replay_shows_exactly_the_logged_states(run_folder):
    log = load_log(run_folder)
    qpos = np.load(run_folder / "trajectory.npz")["qpos"]
    screen = FakeScreen(log.model)
    screen.seeks = [0, 0]  # two scrubs to the newest frame first, then plays from there: stays at the end
    screen.stop_after = 50
    play(log, screen, rate=1.0, clock=iter(np.arange(0, 100, 0.05)).__next__, sleep=lambda s: None)
    rows = {q.tobytes() for q in qpos}
    assert all(shown.tobytes() in rows for shown in screen.shown), "every frame shown is a logged state"
    assert np.array_equal(screen.shown[-1], qpos[-1])
    assert screen.timelines[0] == (len(qpos), 0)

    screen = FakeScreen(log.model)
    k = 437
    screen.seeks = [k - (len(qpos) - 1)]  # the timeline counts back from the newest frame
    screen.pause_for = 10
    screen.stop_after = 5
    play(log, screen, clock=iter(np.arange(0, 100, 0.05)).__next__, sleep=lambda s: None)
    assert all(np.array_equal(s, qpos[k]) for s in screen.shown), "paused on the frame scrubbed to"


def test_live_view_only_reads_the_simulation_and_waits_while_paused():
    sc = load("arm-pid")
    task = simulated(sc)
    plain = simulate(task.build(sc), sc, HEADLESS)
    screens: list[FakeScreen] = []

    def make(model):
        screens.append(FakeScreen(model))
        screens[-1].pause_for = 20
        return screens[-1]

    live = LiveView(make)
    live._clock = iter(np.arange(0, 1000, 0.02)).__next__  # a frame is due at every tick
    slept: list[float] = []
    live._sleep = slept.append
    watched = simulate(task.build(sc), sc, RunContext(out_dir=None, video=False, live=live))
    for key in ("qpos", "qvel", "ctrl"):
        assert np.array_equal(plain[key], watched[key]), f"{key}: watching changed the run"
    screen = screens[0]
    assert len(screen.shown) > 100
    frames = {s.tobytes() for s in screen.shown}
    assert frames <= {q.tobytes() for q in plain["qpos"]}, "every state shown is one the run had"
    # paused for 20 shows: the reset's and the first tick's, then 18 waits of a frame each
    assert slept.count(1.0 / 60.0) == 18, "it waited while paused"
    assert screen.data is not screen.model and screen.model is not task.build(sc).episode.model


def test_replay_refuses_a_folder_that_is_not_a_run(tmp_path, run_folder):
    with pytest.raises(ReplayError, match="no scene.mjb"):
        load_log(tmp_path)
    (tmp_path / "scene.mjb").write_bytes((run_folder / "scene.mjb").read_bytes())
    with pytest.raises(ReplayError, match="no trajectory.npz"):
        load_log(tmp_path)
    np.savez(tmp_path / "trajectory.npz", time=np.zeros(3), qpos=np.zeros((3, 99)))
    with pytest.raises(ReplayError, match="from different runs"):
        load_log(tmp_path)


# --- MuJoCo Studio's web viewer ------------------------------------------------------------------------------


def test_web_viewer_serves_its_page_streams_logged_states_and_scrubs(run_folder):
    in_fresh_process(_job_web_viewer_serves_its_page_streams_logged_states_and_scrubs, run_folder)


def _job_web_viewer_serves_its_page_streams_logged_states_and_scrubs(run_folder):
    log = load_log(run_folder)
    qpos = logged_states(run_folder)
    screen = WebScreen(log.model, "test", port=0)
    stop = threading.Event()
    player = threading.Thread(target=play, args=(log, screen), kwargs={"until": stop.is_set}, daemon=True)
    try:
        player.start()
        page = urllib.request.urlopen(screen.url, timeout=10).read().decode()
        assert "<!doctype html>" in page.lower() and (".wasm" in page or "web_client" in page)
        first = payloads(screen.port, 3)
        assert first and all(logged_frames_in(p, qpos) for p in first), "it streams logged states"
        n = len(qpos)
        for k in (0, 250, 777, n - 1):
            screen.dispatch(studio.SimHistorySnapshot(index=k - (n - 1)))  # as the timeline scrubber sends
            time.sleep(0.3)
            last = payloads(screen.port, 2)[-1]
            assert k in logged_frames_in(last, qpos), f"scrubbed to tick {k}"
        assert screen.paused(), "scrubbing pauses the replay"
    finally:
        stop.set()
        player.join(10)
        screen.close()
    assert not reachable(LOOPBACK, screen.port), "the port is closed when the viewer stops"


def test_web_viewer_listens_on_loopback_only_by_default(run_folder):
    others = machine_addresses()
    if not others:
        pytest.skip("this machine has no non-loopback address to check")
    port, refused = in_fresh_process(_job_listen, run_folder, None, others)
    assert refused == {addr: False for addr in others}, "the viewer is reachable only on the loopback address"
    ipv4 = [a for a in others if ":" not in a]
    if ipv4:  # the check above can see a listening port: with --host it does
        port, reached = in_fresh_process(_job_listen, run_folder, ipv4[0], [ipv4[0], LOOPBACK])
        assert reached == {ipv4[0]: True, LOOPBACK: False}


def _job_listen(run_folder, host, addresses):
    """Open a web viewer (on ``host``, or the default) and report whether each address reaches its port."""
    screen = WebScreen(load_log(run_folder).model, "test", **({"host": host} if host else {}))
    try:
        if host is None:
            assert reachable(LOOPBACK, screen.port)
        return screen.port, {addr: reachable(addr, screen.port) for addr in addresses}
    finally:
        screen.close()


def test_an_explicit_host_prints_its_url_and_the_warning(run_folder):
    ipv4 = [a for a in machine_addresses() if ":" not in a]
    if not ipv4:
        pytest.skip("this machine has no non-loopback IPv4 address")
    port, said = in_fresh_process(_job_said, run_folder, ipv4[0])
    assert said[0] == f"viewer: http://{ipv4[0]}:{port}/  (Ctrl-C stops)"
    assert len(said) == 2 and "WARNING" in said[1] and "no authentication" in said[1]
    port, said = in_fresh_process(_job_said, run_folder, None)
    assert said == [f"viewer: http://{LOOPBACK}:{port}/  (Ctrl-C stops)"], "no warning on loopback"


def _job_said(run_folder, host):
    """What opening a web viewer on ``host`` (None: the default) prints."""
    from dezniro.viewer.screen import open_screen

    said: list[str] = []
    screen = open_screen(load_log(run_folder).model, "test", "web", host=host, say=said.append)
    screen.close()
    return screen.port, said


@pytest.fixture
def reap():
    """Register a child process; it is killed at the end of the test if it still runs (a failed test must not
    leave a viewer listening on a port the next tests would take)."""
    procs: list[subprocess.Popen] = []

    def register(proc: subprocess.Popen) -> subprocess.Popen:
        procs.append(proc)
        return proc

    yield register
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)


def _cli(*args: str, **kw) -> subprocess.Popen:
    env = {**os.environ, "HOME": kw.pop("home")}
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    return subprocess.Popen([str(BIN / "run-scenario"), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, preexec_fn=default_sigint, **kw)


def default_sigint() -> None:
    """A shell without job control starts background jobs with SIGINT ignored, which the child would inherit
    (and rightly honour): the child starts with Ctrl-C's default, as at a terminal."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _url_port(proc: subprocess.Popen) -> int:
    assert proc.stdout is not None
    for line in proc.stdout:
        if line.startswith("viewer: http://"):
            return int(line.split(":")[3].split("/")[0])
    raise AssertionError(f"no viewer URL printed; stderr: {proc.stderr.read() if proc.stderr else ''}")


def test_view_streams_the_live_run_and_stops_when_it_ends(tmp_path, reap):
    out = tmp_path / "live"
    proc = reap(_cli("arm-pid", "--view", "--rate", "3", "--no-video", "--out", str(out), home=str(tmp_path)))
    port = _url_port(proc)
    got = payloads(port, 20)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, stderr
    assert "arm-pid: succeeded" in stdout and "Traceback" not in stderr
    qpos = logged_states(out)
    ticks = [logged_frames_in(p, qpos) for p in got]
    assert all(ticks), "every streamed state is one of the run's own"
    # the rest state at t = 0 (all zeros) also matches any run of zero bytes: a payload shows its latest match
    shown = [max(t) for t in ticks]
    assert shown == sorted(shown) and shown[-1] > shown[0], "the states stream as the run goes"
    assert closes(port), "the viewer stopped with the run"
    assert (out / "report.html").is_file()


def test_ctrl_c_stops_a_viewed_run_cleanly(tmp_path, reap):
    out = tmp_path / "live"
    proc = reap(_cli("arm-pid", "--view", "--rate", "0.5", "--no-video", "--out", str(out), home=str(tmp_path)))
    port = _url_port(proc)
    payloads(port, 2)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert json.loads((out / "metrics.json").read_text())["interrupted"] is True
    assert (out / "report.html").is_file()
    assert closes(port)


def test_replay_command_stops_cleanly_on_ctrl_c(tmp_path, run_folder, reap):
    env = {**os.environ, "HOME": str(tmp_path)}
    env.pop("DISPLAY", None)
    proc = reap(subprocess.Popen([str(BIN / "replay"), str(run_folder), "--rate", "0.5"], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True, env=env, preexec_fn=default_sigint))
    port = _url_port(proc)
    qpos = logged_states(run_folder)
    assert all(logged_frames_in(p, qpos) for p in payloads(port, 3))
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 0 and "Traceback" not in stderr, stderr
    assert closes(port)


# --- bad input: one line, exit 2 -----------------------------------------------------------------------------


@pytest.mark.parametrize("args, message", [
    (["arm-pid", "--view", "--jobs", "2"], "--jobs runs many at once"),
    (["arm-gain-sweep", "--view"], "is a sweep of many headless runs"),
    (["plan-prm", "--view"], "a task with no physics to watch"),
    (["arm-pid", "--view", "--rate", "0"], "--rate 0: expected 0.01 to 100"),
    (["arm-pid", "--view", "--host", "203.0.113.7"], "not an address of this machine"),
    (["arm-pid", "--view", "--host", "nowhere"], "expected an IP address"),
    (["arm-pid", "--host", LOOPBACK], "use it with --view or --replay"),
    (["arm-pid", "--view", "--viewer", "vr"], "expected auto, native or web"),
    (["--replay", "/nonexistent/run"], "no such run folder"),
])
def test_bad_viewer_input_is_one_line_and_exit_2(args, message, tmp_path):
    proc = subprocess.run([str(BIN / "run-scenario"), *args, "--out", str(tmp_path / "o")] if "--replay" not in args
                          else [str(BIN / "run-scenario"), *args], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr


def test_replay_of_a_folder_without_the_log_and_a_port_in_use(tmp_path, run_folder):
    proc = subprocess.run([str(BIN / "replay"), str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "no scene.mjb" in proc.stderr
    with socket.socket() as busy:
        busy.bind((LOOPBACK, 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        for cmd in ([str(BIN / "replay"), str(run_folder), "--port", str(port)],
                    [str(BIN / "run-scenario"), "arm-pid", "--view", "--port", str(port), "--host", LOOPBACK,
                     "--out", str(tmp_path / "o")]):
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
            assert proc.returncode == 2 and "already in use" in proc.stderr, proc.stderr
            assert proc.stderr.count("\n") == 1


@pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (make test installs it)")
def test_headless_chromium_draws_the_replay_with_its_wasm_client(run_folder, tmp_path):
    in_fresh_process(_job_headless_chromium_draws_the_replay_with_its_wasm_client, run_folder, tmp_path)


def _job_headless_chromium_draws_the_replay_with_its_wasm_client(run_folder, tmp_path):
    """Studio's browser client renders with software WebGL here: the 3-D view is drawn, not blank."""
    log = load_log(run_folder)
    screen = WebScreen(log.model, "test")
    stop = threading.Event()
    player = threading.Thread(target=play, args=(log, screen), kwargs={"until": stop.is_set}, daemon=True)
    player.start()
    try:
        with Browser(width=1200, height=800) as b:
            b.open(screen.url)
            deadline = time.monotonic() + 60
            spread = 0.0
            while time.monotonic() < deadline:
                has_gl = b.evaluate("(() => { const c = document.querySelector('canvas');"
                                    " return !!c && c.width > 0; })()")
                if has_gl:
                    shot = iio.imread(b.screenshot())[..., :3].astype(float)
                    h, w = shot.shape[:2]
                    spread = float(shot[h // 4: 3 * h // 4, w // 4: 3 * w // 4].std())  # the 3-D view
                    if spread > 20.0:
                        break
                time.sleep(1.0)
            (tmp_path / "viewer.png").write_bytes(b.screenshot())
            assert spread > 20.0, f"the 3-D view stayed blank (pixel spread {spread:.1f}); see {tmp_path}"
    finally:
        stop.set()
        player.join(10)
        screen.close()


@pytest.fixture
def x_display(tmp_path):
    """A virtual X display (Debian's xvfb, installed by make test) for MuJoCo's native viewer window."""
    if shutil.which("Xvfb") is None:
        pytest.skip("Debian's xvfb is not installed (make test installs it): no display for the native viewer")
    number = 90 + os.getpid() % 100
    proc = subprocess.Popen(["Xvfb", f":{number}", "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 10
    while not Path(f"/tmp/.X11-unix/X{number}").exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            pytest.skip("Xvfb did not start")
        time.sleep(0.05)
    yield f":{number}"
    proc.terminate()
    proc.wait(10)


def test_with_a_display_view_opens_mujocos_window_and_the_run_is_unchanged(tmp_path, x_display):
    out, plain = tmp_path / "viewed", tmp_path / "plain"
    env = {**os.environ, "HOME": str(tmp_path), "DISPLAY": x_display}
    proc = subprocess.run([str(BIN / "run-scenario"), "arm-pid", "--view", "--rate", "6", "--no-video", "--out",
                           str(out)], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "viewer: http" not in proc.stdout, "with a display, the native window is used, not the web viewer"
    plain.mkdir()
    runner.execute(load("arm-pid"), plain, video=False)
    with np.load(out / "trajectory.npz") as a, np.load(plain / "trajectory.npz") as b:
        assert np.array_equal(a["qpos"], b["qpos"]) and np.array_equal(a["ctrl"], b["ctrl"])
