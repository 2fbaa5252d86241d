"""CI regression: every scenario in scenarios/ runs headless and meets the criteria in its own file."""

import dataclasses
import json

import numpy as np
import pytest

from dezniro import runner
from dezniro.scenario import scenario_files, with_duration
from dezniro.tasks import load, task_of

NAMES = sorted(scenario_files())


def ci_scenario(name):
    sc = load(name)
    if sc.common.ci.duration_s is not None:
        sc = with_duration(sc, sc.common.ci.duration_s)
    return sc


@pytest.mark.parametrize("name", NAMES)
def test_scenario_meets_its_criteria(name, tmp_path):
    sc = ci_scenario(name)
    assert sc.common.success, f"{name} states no success criteria"
    report = runner.execute(sc, tmp_path, video=False)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["success"] is sc.common.expect.success, metrics.get("reason")
    # The verdict is the criteria, re-checked here from the written metrics.
    failures = [c.failure(metrics.get(c.metric)) for c in sc.common.success]
    assert (not any(failures)) is metrics["success"]
    assert report.exit_code == (0 if metrics["success"] else 1)
    # Every metric written is one the task declares (criteria are checked against the declaration at load).
    header = {"scenario", "seed", "task", "success", "reason", "diverged", "interrupted"}
    undeclared = set(metrics) - header - task_of(sc).metric_names(sc)
    assert not undeclared, undeclared


def test_payload_with_old_gains_fails_on_joints_1_and_2(tmp_path):
    """The lab saw joints 1 and 2 unable to hold 30 kg with Kp = 500; MuJoCo shows the same."""
    report = runner.execute(load("arm-payload"), tmp_path, video=False)
    m = report.metrics
    assert abs(m["final_error_q1_rad"]) > 0.2 and m["max_target_error_m"] > 0.5
    assert abs(m["final_error_q0_rad"]) < 0.01, "the yaw joint carries no gravity load"


def test_feedforward_beats_the_retuned_pid(tmp_path):
    m = runner.execute(load("arm-payload-feedforward"), tmp_path, video=False).metrics
    assert m["rms_tracking_error_m"] < m["baseline_rms_tracking_error_m"]
    assert m["max_gain_ratio"] < 1.0


def test_gain_sweep_outputs(tmp_path):
    runner.execute(load("arm-gain-sweep"), tmp_path, video=False)
    lines = (tmp_path / "gain_sweep.csv").read_text().strip().splitlines()
    assert len(lines) == 1 + 8 * 3
    table = (tmp_path / "gain_sweep.md").read_text()
    assert table.count("\n") == 2 + 8 * 3 and "500/0/750" in table
    for joint in ("q0", "q1", "q2"):
        assert (tmp_path / f"sweep_{joint}.png").stat().st_size > 0
    # Kd = 0 leaves the joints undamped (there is no joint friction in the model): MuJoCo says oscillatory.
    assert "| 10/0/0 | q1 | " in table and "oscillatory" in table.split("| 10/0/0 | q1 |")[1].split("\n")[0]


def test_same_seed_same_metrics_to_the_bit(run_twice):
    a, b = run_twice("arm-pid")
    assert (a / "metrics.json").read_bytes() == (b / "metrics.json").read_bytes()
    ta, tb = np.load(a / "trajectory.npz"), np.load(b / "trajectory.npz")
    for key in ta.files:
        assert ta[key].tobytes() == tb[key].tobytes(), key


@pytest.mark.slow
def test_parallel_sweep_equals_serial(tmp_path):
    sc = load("arm-gain-sweep", ["duration_s=3.0"])
    serial = sc.with_params(dataclasses.replace(sc.params, sweep=dataclasses.replace(sc.params.sweep, jobs=1)))
    (tmp_path / "p").mkdir()
    (tmp_path / "s").mkdir()
    runner.execute(sc, tmp_path / "p", video=False, jobs=2)
    runner.execute(serial, tmp_path / "s", video=False)
    assert (tmp_path / "p" / "metrics.json").read_bytes() == (tmp_path / "s" / "metrics.json").read_bytes()
