"""Campaigns: run-sweep over grids and seeds on a local pool or Ray, its aggregates, faults and resume;
run-tune with differential evolution; bad input refused before anything starts."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from dezniro import runner
from dezniro.campaign.aggregate import point_summary, wilson
from dezniro.campaign.plan import make_plan, parse_grid, parse_seeds, toml_value
from dezniro.campaign.sweep import run_sweep
from dezniro.campaign.tune import INFEASIBLE, Constraint, Objective, TuneSpec, make_objective, tune
from dezniro.errors import ScenarioError
from dezniro.scenario.files import parse_override
from dezniro.tasks import load
from dezniro.workers.backends import LocalBackend, available_cpus

BIN = Path(sys.executable).parent
GRID = "controller.kp=[[300.0, 300.0, 300.0], [500.0, 500.0, 500.0]]"

try:
    import ray  # noqa: F401

    HAVE_RAY = True
except ImportError:
    HAVE_RAY = False


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


# --- the plan -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [1, -2.5, 1e-6, True, "elbow-up", [1.0, 2.0, 3.0], [[0.0, -5.0, 0.0]],
                                   {"force_n": [4.0, -20.0, 0.0], "release": True}])
def test_grid_values_go_through_set_unchanged(value):
    assert parse_override(f"k={toml_value(value)}")[1] == value


def test_grid_and_seed_syntax():
    assert parse_grid("controller.kp=[[1,2,3],[4,5,6]]") == ("controller.kp", [[1, 2, 3], [4, 5, 6]])
    assert parse_seeds("3..5") == (3, 4, 5)
    for bad, message in (("controller.kp=[]", "empty"), ("controller.kp=5", "array"), ("=[1]", "no key")):
        with pytest.raises(ScenarioError, match=message):
            parse_grid(bad)
    with pytest.raises(ScenarioError, match="below A"):
        parse_seeds("5..2")
    with pytest.raises(ScenarioError, match="expected A..B"):
        parse_seeds("1-5")


def test_plan_is_the_cross_product_validated_as_set_is():
    plan = make_plan("arm-pid", [GRID, "controller.kd=[[500.0,500.0,500.0],[750.0,750.0,750.0],[900.0,900.0,900.0]]"],
                     "0..1")
    assert len(plan.runs) == 2 * 3 * 2 and len({r.overrides for r in plan.runs}) == 12
    assert plan.runs[0].overrides[-1] == "seed=0" and plan.metric == "max_target_error_m"
    with pytest.raises(ScenarioError, match="controller.kq"):
        make_plan("arm-pid", ["controller.kq=[1.0]"])
    with pytest.raises(ScenarioError, match="key 'controller.kp'"):
        make_plan("arm-pid", ["controller.kp=[[1.0, 2.0]]"])  # 2 gains for 3 joints: the scenario's own check
    with pytest.raises(ScenarioError, match="empty sweep"):
        make_plan("arm-pid")
    with pytest.raises(ScenarioError, match="already a sweep"):
        make_plan("arm-gain-sweep", seeds="0..1")


def test_shipped_campaigns_are_valid_plans():
    from dezniro.campaign.plan import campaign_files

    assert {"brick-pass-robustness", "wall-force", "arm-gain"} <= set(campaign_files())
    assert len(make_plan("brick-pass-robustness").runs) == 100
    assert len(make_plan("wall-force").runs) == 20 and len(make_plan("arm-gain").runs) == 9


# --- aggregates -----------------------------------------------------------------------------------------------


def test_wilson_interval_matches_the_closed_form():
    z = 1.959963984540054
    for k, n in ((0, 10), (3, 10), (10, 10), (57, 100)):
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
        assert wilson(k, n) == pytest.approx((centre - half, centre + half), abs=1e-9)


def test_point_summary_counts_crashes_as_failures_and_skips_interrupted():
    rows = [{"status": s, "metrics": {} if v is None else {"e_m": v, "ok": v < 0.5}} for s, v in
            (("succeeded", 0.1), ("succeeded", 0.2), ("failed", 0.9), ("crashed", None), ("interrupted", 0.3))]
    s = point_summary(rows)
    assert (s["runs"], s["judged"], s["succeeded"], s["crashed"]) == (5, 4, 2, 1)
    assert s["success_rate"] == 0.5
    assert s["metrics"]["e_m"]["median"] == pytest.approx(0.2)  # of 0.1, 0.2, 0.9: the interrupted one is out
    assert s["metrics"]["e_m"]["p95"] == pytest.approx(np.percentile([0.1, 0.2, 0.9], 95))
    assert s["metrics"]["ok"]["fraction_true"] == pytest.approx(2 / 3)


# --- backends -------------------------------------------------------------------------------------------------


def crash_on_two(x: int) -> int:
    if x == 2:
        os._exit(3)  # the worker process dies, as a segfault would kill it
    if x == 3:
        raise ValueError("bad item")
    time.sleep(0.05)
    return x * x


def test_local_pool_records_the_crashed_item_and_goes_on():
    backend = LocalBackend(2)
    outcomes = dict(backend.outcomes(crash_on_two, list(range(8))))
    assert sorted(outcomes) == list(range(8))
    assert outcomes[2].crashed and not any(outcomes[i].crashed for i in outcomes if i != 2)
    assert outcomes[3].error == "ValueError: bad item"
    assert [outcomes[i].value for i in (0, 1, 4, 5, 6, 7)] == [0, 1, 16, 25, 36, 49]


def test_local_pool_is_sized_from_the_cpus_this_process_may_use():
    assert LocalBackend().workers == len(os.sched_getaffinity(0)) == available_cpus()


# --- sweeps ---------------------------------------------------------------------------------------------------


@pytest.fixture(scope="session")  # built once a worker: xdist interleaves modules
def small_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "sweep"
    out.mkdir()
    plan = make_plan("arm-pid", [GRID], "0..1")
    backend = LocalBackend(2)
    result = run_sweep(plan, backend, out)
    return plan, out, result


def test_each_run_of_a_sweep_is_a_run_of_the_runner(small_sweep, tmp_path):
    plan, out, result = small_sweep
    rows = read_csv(out / "sweep.csv")
    assert [r["folder"] for r in rows] == [f"run-{i:05d}" for i in range(4)]
    assert [r["status"] for r in rows] == ["failed", "failed", "succeeded", "succeeded"]
    alone = tmp_path / "alone"
    alone.mkdir()
    runner.execute(load("arm-pid", list(plan.runs[2].overrides)), alone, video=False)
    assert json.loads((out / "run-00002" / "metrics.json").read_text()) == json.loads(
        (alone / "metrics.json").read_text()), "a sweep's run is the same run as run-scenario's"
    assert float(rows[2]["max_target_error_m"]) == json.loads((alone / "metrics.json").read_text())[
        "max_target_error_m"]


def test_sweep_summary_and_pages(small_sweep):
    plan, out, result = small_sweep
    summary = json.loads((out / "summary.json").read_text())
    rates = [p["success_rate"] for p in summary["points"]]
    assert rates == [0.0, 1.0] and summary["points"][1]["success_rate_ci95"] == pytest.approx(list(wilson(2, 2)))
    assert "| [300,300,300] | 2 | 0 | 0 % [0, 66] |" in (out / "summary.md").read_text()
    assert (out / "sweep_controller_kp.svg").stat().st_size > 0
    report = (out / "report.html").read_text()
    assert "sweep complete: 2 of 4 finished runs succeeded" in report and "run-00003/metrics.json" in report
    assert "run-00000/metrics.json" in (out / "index.html").read_text(), "a lean run's row links its metrics"
    assert "sweep/report.html" in (out.parent / "index.html").read_text(), "the sweep is in the folder of runs"
    assert json.loads((out / "metrics.json").read_text())["success"] is True


def test_a_sweeps_runs_are_lean_unless_asked_for_everything(small_sweep, tmp_path):
    """By default each run of a sweep writes its metrics.json and run.json and nothing else (the rest is most of a
    short run's cost); ``outputs="full"`` writes what run-scenario writes, with the same metrics."""
    plan, out, _ = small_sweep
    lean = {p.name for p in (out / "run-00002").iterdir()}
    assert lean == {"metrics.json", "run.json", "sweep-run.json"}
    assert json.loads((out / "run-00002" / "run.json").read_text())["outputs"] == "lean"
    one = make_plan("arm-pid", ["controller.kp=[[500.0, 500.0, 500.0]]"], "0..0")  # run-00002's point and seed
    run_sweep(one, LocalBackend(1), tmp_path, outputs="full")
    full = {p.name for p in (tmp_path / "run-00000").iterdir()}
    assert {"trajectory.npz", "scene.mjb", "report.html", "scenario.toml", "joint_error.svg"} <= full
    same = json.loads((tmp_path / "run-00000" / "metrics.json").read_text())
    lean_metrics = json.loads((out / "run-00002" / "metrics.json").read_text())
    assert {k: v for k, v in same.items() if not k.endswith("_wall_s")} == {
        k: v for k, v in lean_metrics.items() if not k.endswith("_wall_s")}


def test_resume_runs_only_what_is_missing_or_changed(small_sweep, tmp_path):
    plan, out, _ = small_sweep
    copy = tmp_path / "copy"
    subprocess.run(["cp", "-a", str(out), str(copy)], check=True)
    (copy / "run-00001" / "metrics.json").unlink()
    record = json.loads((copy / "run-00003" / "sweep-run.json").read_text())
    (copy / "run-00003" / "sweep-run.json").write_text(json.dumps({**record, "hash": "another file"}))
    before = {f: (copy / f / "metrics.json").stat().st_mtime_ns for f in ("run-00000", "run-00002")}
    result = run_sweep(plan, LocalBackend(2), copy, resume=True)
    assert result.resumed == 2
    assert {f: (copy / f / "metrics.json").stat().st_mtime_ns for f in before} == before, "complete runs kept"
    assert [r["status"] for r in read_csv(copy / "sweep.csv")] == ["failed", "failed", "succeeded", "succeeded"]


@pytest.mark.skipif(not HAVE_RAY, reason="Ray is not installed (make venv installs requirements-ray.lock)")
def test_ray_and_the_local_pool_give_the_same_sweep_csv(small_sweep, tmp_path):
    from dezniro.workers.backends import RayBackend

    plan, out, _ = small_sweep
    backend = RayBackend(jobs=2)
    try:
        run_sweep(plan, backend, tmp_path)
    finally:
        backend.close()
    local, on_ray = read_csv(out / "sweep.csv"), read_csv(tmp_path / "sweep.csv")
    strip = [{k: v for k, v in r.items() if not k.endswith("wall_s")} for r in local]
    assert strip == [{k: v for k, v in r.items() if not k.endswith("wall_s")} for r in on_ray]


def _sweep_cli(*args: str, **kw) -> subprocess.Popen:
    # A shell without job control starts background jobs with SIGINT ignored, which the child would inherit
    # (and rightly honour): the child starts with Ctrl-C's default, as at a terminal.
    return subprocess.Popen([str(BIN / "run-sweep"), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), **kw)


def test_ctrl_c_keeps_finished_runs_and_resume_finishes_the_sweep(tmp_path):
    out = tmp_path / "sweep"
    proc = _sweep_cli("arm-pid", "--seeds", f"0..{SEEDS - 1}", "--jobs", "2", "--out", str(out),
                      start_new_session=True)
    try:
        _interrupt_then_resume(proc, out)
    finally:
        if proc.poll() is None:  # a failed test leaves no sweep running
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)


SEEDS, STOP_AFTER = 16, 4  # a sweep of 16 runs, Ctrl-C once 4 have finished


def _interrupt_then_resume(proc: subprocess.Popen, out: Path) -> None:
    finished = 0
    assert proc.stdout is not None
    for line in proc.stdout:
        finished += line.startswith("run-sweep: ") and f"/{SEEDS} run-" in line
        if finished == STOP_AFTER:
            os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C reaches the whole process group
            break
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    rows = read_csv(out / "sweep.csv")
    assert STOP_AFTER <= len(rows) < SEEDS
    assert {r["status"] for r in rows} <= {"succeeded", "interrupted"}
    assert "interrupted by the user" in json.loads((out / "metrics.json").read_text())["reason"]
    assert not list(out.rglob("*.partial*")), "nothing half-written"
    complete = sum(r["status"] == "succeeded" for r in rows)
    proc = _sweep_cli("arm-pid", "--seeds", f"0..{SEEDS - 1}", "--jobs", "2", "--out", str(out), "--resume",
                      "--quiet")
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    assert f"{complete} runs already complete" in stdout
    rows = read_csv(out / "sweep.csv")
    assert len(rows) == SEEDS and {r["status"] for r in rows} == {"succeeded"}


@pytest.mark.parametrize("args, message", [
    (["arm-pid", "--grid", "controller.kq=[1.0]"], "controller.kq"),
    (["arm-pid", "--grid", "controller.kp=[]"], "the array is empty"),
    (["arm-pid", "--seeds", "9..3"], "B = 3 is below A = 9"),
    (["arm-pid", "--seeds", "0..3", "--jobs", "0"], "--jobs 0: expected 1 or more"),
    (["arm-pid", "--seeds", "0..3", "--jobs", "-1"], "--jobs -1: expected 1 or more"),
    (["arm-pid"], "empty sweep"),
    (["arm-pid", "--seeds", "0..3", "--backend", "ray", "--address", "127.0.0.1:9"], "no Ray cluster reachable"),
    (["arm-pid", "--seeds", "0..3", "--backend", "dask"], "expected local or ray"),
    (["arm-pid", "--seeds", "0..3", "--resume"], "--resume needs --out"),
    (["arm-pid", "--seeds", "0..3", "--resume", "--force", "--out", "s"], "--resume and --force"),
])
def test_bad_sweep_input_is_one_line_exit_2_and_nothing_starts(args, message, tmp_path):
    proc = subprocess.run([str(BIN / "run-sweep"), *args], capture_output=True, text=True, timeout=120,
                          cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and message in proc.stderr, proc.stderr
    assert not (tmp_path / "runs").exists(), "nothing started"


def test_ray_missing_is_one_line_saying_how_to_get_it(tmp_path):
    fake = tmp_path / "noray" / "ray"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('No module named ray')\n")
    env = {**os.environ, "PYTHONPATH": str(fake.parent)}
    proc = subprocess.run([str(BIN / "run-sweep"), "arm-pid", "--seeds", "0..1", "--backend", "ray"],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path, env=env)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert "Ray is not installed; pip install 'dezniro[ray]'" in proc.stderr


# --- tuning ---------------------------------------------------------------------------------------------------


def test_penalty_ranks_infeasible_behind_feasible_and_by_violation():
    objective = Objective("arm-step", ("controller.kp",), (3,), "step_itae_rad_s2",
                          (Constraint("step_overshoot_max_pct", "<=", 2.0),))
    assert objective.overrides([1, 2, 3]) == ["controller.kp=[1.0, 2.0, 3.0]"]
    feasible = objective.score({"step_itae_rad_s2": 50.0, "step_overshoot_max_pct": 1.0})
    slightly = objective.score({"step_itae_rad_s2": 1.0, "step_overshoot_max_pct": 2.5})
    badly = objective.score({"step_itae_rad_s2": 1.0, "step_overshoot_max_pct": 40.0})
    unmeasured = objective.score({"step_itae_rad_s2": 1.0, "step_overshoot_max_pct": None})
    assert feasible == 50.0 < INFEASIBLE < slightly < badly < unmeasured


def test_tune_searches_with_runs_in_physics_and_its_best_scores_as_reported():
    spec = TuneSpec(name="t", base="arm-step", keys=("controller.kp",), bounds=(((50.0, 600.0),),),
                    metric="step_itae_rad_s2", constraints=(Constraint("step_overshoot_max_pct", "<=", 2.0),),
                    maxiter=2, popsize=2, seed=0)
    objective, bounds = make_objective(spec)
    assert bounds == [(50.0, 600.0)] * 3
    backend = LocalBackend(2)
    try:
        result = tune(spec, backend)
    finally:
        backend.close()
    assert len(result.generations) == 2 and result.evaluations >= 3 * 2 * 2
    assert objective(result.best_x) == pytest.approx(result.best_score), "the reported best is that run's score"
    with pytest.raises(ScenarioError, match="not a metric"):
        make_objective(TuneSpec("t", "arm-step", ("controller.kp",), (((1.0, 2.0),),), "itae", ()))


@pytest.mark.parametrize("args, message", [
    (["arm-step", "--params", "controller.kp", "--objective", "step_itae_rad_s2"], "needs its search range"),
    (["arm-step", "--params", "controller.kp", "--bounds", "controller.kp=5..1", "--objective", "x"], "LO < HI"),
    (["arm-step", "--params", "controller.kq", "--bounds", "controller.kq=1..5", "--objective", "step_itae_rad_s2"],
     "no such key"),
    (["arm-step-itae", "--jobs", "0"], "--jobs 0"),
    (["arm-step-itae", "--maxiter", "0"], "--maxiter 0"),
])
def test_bad_tune_input_is_one_line_and_exit_2(args, message, tmp_path):
    proc = subprocess.run([str(BIN / "run-tune"), *args], capture_output=True, text=True, timeout=120,
                          cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and message in proc.stderr, proc.stderr


def test_a_sweep_folder_taken_says_how_to_go_on_and_force_starts_it_again(tmp_path):
    """run-sweep into a folder holding a sweep: refused in one line naming --resume and --force; --force starts
    the sweep again there (the previous sweep's runs gone); a folder that holds no run is never cleared, and
    run-tune says the same of its folder."""
    def sweep(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([str(BIN / "run-sweep"), "arm-pid", "--jobs", "1", "--quiet", *args],
                              capture_output=True, text=True, timeout=300, check=False)

    out = tmp_path / "sweep"
    assert sweep("--seeds", "0..1", "--out", str(out)).returncode == 0
    taken = sweep("--seeds", "2..2", "--out", str(out))
    assert taken.returncode == 2 and taken.stderr.count("\n") == 1, taken.stderr
    assert "--resume" in taken.stderr and "--force" in taken.stderr
    again = sweep("--seeds", "2..2", "--out", str(out), "--force")
    assert again.returncode == 0, again.stderr
    rows = read_csv(out / "sweep.csv")
    assert [r["seed"] for r in rows] == ["2"] and len([p for p in out.iterdir() if p.name.startswith("run-")]) == 1
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    refused = sweep("--seeds", "0..0", "--out", str(mine), "--force")
    assert refused.returncode == 2 and "not clearing it" in refused.stderr
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]
    tune = subprocess.run([str(BIN / "run-tune"), "arm-step-itae", "--out", str(mine)], capture_output=True,
                          text=True, timeout=120, check=False)
    assert tune.returncode == 2 and "--force" in tune.stderr and tune.stderr.count("\n") == 1, tune.stderr
    tune = subprocess.run([str(BIN / "run-tune"), "arm-step-itae", "--out", str(mine), "--force"],
                          capture_output=True, text=True, timeout=120, check=False)
    assert tune.returncode == 2 and "not clearing it" in tune.stderr
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]


def test_a_sweep_started_with_ctrl_c_ignored_ignores_it_in_its_workers_too(tmp_path):
    """A job started in the background of a shell without job control has SIGINT ignored: neither the sweep
    nor its workers' runs are interrupted by a SIGINT to the process group."""
    out = tmp_path / "sweep"
    proc = subprocess.Popen([str(BIN / "run-sweep"), "arm-pid", "--seeds", "0..7", "--jobs", "2", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            if "/8 run-" in line:
                os.killpg(proc.pid, signal.SIGINT)
                break
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, stderr
    assert [r["status"] for r in read_csv(out / "sweep.csv")] == ["succeeded"] * 8
