"""Sweeps on a Ray cluster whose worker shares no disk with the driver: a head node on this machine with no
CPU (so no run is made where the driver's files are) and a worker node in its own mount namespace, where
the sweep's folder, and the user's scenario and controller files in it, are a private, empty tmpfs. Every
run must come back into the driver's folder, and --resume must fill the gaps the same way."""

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dezniro.paths import SCENARIOS_DIR

BIN = Path(sys.executable).parent
pytest.importorskip("ray")

USER_PID = '''
import numpy as np


class MyPid:
    def reset(self, model, data, task):
        self.task = task
        self.qadr = [model.jnt_qposadr[model.joint(j).id] for j in task.joints]
        self.dadr = [model.jnt_dofadr[model.joint(j).id] for j in task.joints]

    def __call__(self, data):
        q, qd, _ = self.task.reference(data.time)
        return 500.0 * (q - data.qpos[self.qadr]) + 750.0 * (qd - data.qvel[self.dadr])
'''


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start(args: list[str], env: dict[str, str]) -> subprocess.Popen:
    """A ``ray start --block`` in its own process group: ending the group ends every Ray process it made."""
    return subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


def wait_for_cpus(address: str, env: dict[str, str], cpus: float, free: bool = False) -> float:
    """The cluster's CPUs (or its free ones) once they reach ``cpus``, or after a minute."""
    what = "available_resources" if free else "cluster_resources"
    probe = (f"import ray, time; ray.init(address='{address}', log_to_driver=False); t = time.time() + 60\n"
             f"while ray.{what}().get('CPU', 0) < {cpus} and time.time() < t: time.sleep(0.2)\n"
             f"print(ray.{what}().get('CPU', 0))")
    ready = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, timeout=120)
    return float(ready.stdout.strip().splitlines()[-1])


def hidden_node(address: str, hidden: Path, env: dict[str, str], cpus: int) -> subprocess.Popen:
    """A worker node in its own mount namespace, where ``hidden`` is a private, empty tmpfs."""
    return start(["unshare", "-m", "sh", "-c", f"mount -t tmpfs none {hidden} && exec {BIN / 'ray'} start "
                  f"--address={address} --node-ip-address=127.0.0.1 --num-cpus={cpus} --block"], env)


def end(node: subprocess.Popen, grace_s: float = 3.0) -> None:
    """SIGTERM lets a node stop its processes; what is left of its group (daemons) is killed."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(node.pid, signal.SIGTERM)
    with contextlib.suppress(subprocess.TimeoutExpired):
        node.wait(timeout=grace_s)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(node.pid, signal.SIGKILL)


@pytest.fixture(scope="session")
def cluster(tmp_path_factory):
    """(address, the folder the worker node cannot see, env) of a two-node cluster on loopback."""
    if os.geteuid() != 0 or subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode != 0:
        pytest.skip("needs root and unshare for a node that shares no disk")
    hidden = tmp_path_factory.mktemp("driver")
    port = free_port()
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "PATH": f"{BIN}:{os.environ.get('PATH', '')}",
           # a dead node is found in ~3 s, not Ray's default ~30 s (the nodes are on this machine's loopback)
           "RAY_health_check_period_ms": "1000", "RAY_health_check_timeout_ms": "1000",
           "RAY_health_check_failure_threshold": "3"}
    head = start([str(BIN / "ray"), "start", "--head", f"--port={port}", "--node-ip-address=127.0.0.1", "--num-cpus=0",
                  "--include-dashboard=false", "--disable-usage-stats", "--block"], env)
    address = f"127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            time.sleep(0.2)
    worker = hidden_node(address, hidden, env, 2)
    try:
        assert wait_for_cpus(address, env, 2) == 2.0
        yield address, hidden, env
    finally:
        for node in (worker, head):
            end(node)


def sweep(address, env, *args):
    return subprocess.run([str(BIN / "run-sweep"), *args, "--backend", "ray", "--address", address, "--quiet"],
                          capture_output=True, text=True, env=env, timeout=300)


def test_a_sweep_of_the_users_files_on_a_node_without_them_brings_every_run_back(cluster):
    address, hidden, env = cluster
    user = hidden / "mine"
    user.mkdir()
    (user / "my_pid.py").write_text(USER_PID)
    (user / "my-arm.toml").write_text((SCENARIOS_DIR / "arm-pid.toml").read_text() +
                                      '\n[controllers]\narm = "my_pid.py:MyPid"\n')
    out = hidden / "sweep"
    done = sweep(address, env, str(user / "my-arm.toml"), "--seeds", "0..3", "--out", str(out), "--outputs", "full")
    assert done.returncode == 0, done.stderr
    for k in range(4):
        run = out / f"run-{k:05d}"
        metrics = json.loads((run / "metrics.json").read_text())
        assert metrics["success"] is True, metrics
        assert {"trajectory.npz", "run.json", "report.html", "sweep-run.json"} <= {p.name for p in run.iterdir()}
        assert json.loads((run / "run.json").read_text())["controllers"]["arm"]["class"] == "MyPid"
    summary = json.loads((out / "metrics.json").read_text())
    assert summary["succeeded"] == 4 and summary["errors"] == 0

    # --resume: a run deleted on the driver is made again on the worker, the others are kept
    for path in sorted((out / "run-00002").iterdir()):
        path.unlink()
    (out / "run-00002").rmdir()
    again = sweep(address, env, str(user / "my-arm.toml"), "--seeds", "0..3", "--out", str(out), "--resume")
    assert again.returncode == 0, again.stderr
    assert "3 runs already complete were kept, 1 run now" in again.stdout
    assert json.loads((out / "run-00002" / "metrics.json").read_text())["success"] is True


def test_a_file_named_outside_the_scenarios_folder_is_refused_before_the_sweep(cluster, tmp_path):
    address, hidden, env = cluster
    (tmp_path / "elsewhere.py").write_text(USER_PID)
    scenario = hidden / "outside.toml"
    scenario.write_text((SCENARIOS_DIR / "arm-pid.toml").read_text() +
                        f'\n[controllers]\narm = "{tmp_path / "elsewhere.py"}:MyPid"\n')
    done = sweep(address, env, str(scenario), "--seeds", "0..1", "--out", str(hidden / "refused"))
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "outside the scenario's folder" in lines[0], done.stderr
    assert not (hidden / "refused").exists()


def running_a_run(node: subprocess.Popen) -> bool:
    """Whether one of the node's Ray workers is executing a run (Ray titles a busy worker ``ray::<task>``,
    an idle one ``ray::IDLE``)."""
    import psutil  # Ray's own dependency

    with contextlib.suppress(psutil.Error):
        for proc in psutil.Process(node.pid).children(recursive=True):
            with contextlib.suppress(psutil.Error):
                if any("ray::_call" in part for part in proc.cmdline()):
                    return True
    return False


def test_a_node_killed_mid_sweep_its_run_crashes_the_sweep_finishes_and_resume_fills_it(cluster):
    """A second worker node (1 CPU) killed (SIGKILL to all its processes) while it makes a run, once two runs
    are back: that run is recorded crashed (Ray's NodeDiedError), the sweep finishes on the other node (exit 1:
    a crash), and --resume makes the crashed run again."""
    address, hidden, env = cluster
    extra = hidden_node(address, hidden, env, 1)
    try:
        assert wait_for_cpus(address, env, 3) == 3.0
        out = hidden / "killed"
        args = [str(BIN / "run-sweep"), "arm-pid", "--seeds", "0..9", "--backend", "ray", "--address", address,
                "--out", str(out), "--quiet", "--outputs", "full"]  # full runs: ~1 s each, time to be killed in
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        deadline = time.monotonic() + 120
        while not (len(list(out.glob("run-*/metrics.json"))) >= 2 and running_a_run(extra)) \
                and time.monotonic() < deadline:
            time.sleep(0.02)
        assert running_a_run(extra), "the extra node never got a run"
        with contextlib.suppress(ProcessLookupError):
            os.killpg(extra.pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=300)
    finally:
        end(extra, grace_s=0.1)
    summary = json.loads((out / "metrics.json").read_text())
    assert proc.returncode == 1, err
    assert summary["crashed"] >= 1 and summary["succeeded"] + summary["crashed"] == 10, summary
    again = sweep(address, env, "arm-pid", "--seeds", "0..9", "--out", str(out), "--resume")
    assert again.returncode == 0, again.stderr
    assert json.loads((out / "metrics.json").read_text())["succeeded"] == 10


def test_ctrl_c_of_the_driver_cancels_the_remote_runs_and_keeps_what_finished(cluster):
    address, hidden, env = cluster
    out = hidden / "stopped"
    args = [str(BIN / "run-sweep"), "arm-pid", "--seeds", "0..19", "--backend", "ray", "--address", address,
            "--out", str(out), "--quiet"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while len(list(out.glob("run-*/metrics.json"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    finished = [json.loads(p.read_text()) for p in out.glob("run-*/metrics.json")]
    assert 2 <= len(finished) < 20 and all(m["success"] for m in finished)
    assert wait_for_cpus(address, env, 2, free=True) == 2.0, "the remote runs were cancelled: every CPU is free"
