"""CI regression: every scenario in scenarios/ runs headless and meets the criteria in its own file."""

import csv
import dataclasses
import io
import json
import re

import numpy as np
import pytest

from dezniro import runner
from dezniro.scenario import scenario_files
from dezniro.tasks import load, task_of, with_duration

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
    undeclared = {k for k in set(metrics) - header if not task_of(sc).reports(k)}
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
    rows = 10  # the lab's 8 and the 2 its text adds
    lines = list(csv.DictReader(io.StringIO((tmp_path / "gain_sweep.csv").read_text())))
    assert len(lines) == rows * 3
    table = (tmp_path / "gain_sweep.md").read_text()
    summary = [line for line in table.splitlines() if re.match(r"\| \d+ \| [^|]+ \| [^|]+ \| [^|]+ \| [^|]+ \|$", line)]
    assert len(summary) == rows
    for joint in ("q0", "q1", "q2"):
        assert (tmp_path / f"sweep_{joint}.svg").stat().st_size > 0
    m = json.loads((tmp_path / "metrics.json").read_text())
    # Each row's agreement in the table is the metric's, and both follow from the classes in the CSV.
    for i, line in enumerate(summary, start=1):
        cells = [c.strip() for c in line.strip("|").split("|")]
        first = lines[3 * (i - 1)]
        mujoco = {c.replace("-", " ") for c in first["mujoco_classes"].split()}
        agrees = first["lab_class"] in mujoco
        assert m[f"row_{i}_agrees_with_lab"] is agrees, (i, first["lab_class"], mujoco)
        assert cells[4] == ("yes" if agrees else "**no**")
    assert m["rows_agreeing"] + m["rows_disagreeing"] == rows
    # Kd = 0 leaves the joints undamped (there is no joint friction in the model): oscillatory, never settled,
    # and its loop energy conserved within a few % by the symplectic step, so it is not called unstable.
    assert "oscillatory" in summary[0].split("|")[4] and not m["row_1_q1_settled"]
    assert m["row_3_energy_growth"] < 0.05 and m["row_3_unstable"] is False
    # A PD row with damping only loses energy.
    assert m["row_8_energy_growth"] < 1e-9
    # Rows with an integral are not judged by the PD's energy.
    assert m["row_10_energy_growth"] is None


def test_payload_sweep_rows_are_the_labs_table_4(tmp_path):
    """All four rows of the lab's Table 4 with per-joint gains; the unloaded gains cannot hold the payload
    (the joint ends short by most of its step), the Kd = 0 row oscillates, the retuned row is stable."""
    report = runner.execute(load("arm-payload-sweep"), tmp_path, video=False)
    assert report.exit_code == 0, report.metrics.get("reason")
    m = report.metrics
    assert m["rows"] == 4
    assert m["row_1_q1_steady_state_error_rad"] > 0.5  # 30 kg against Kp = 500: most of a 1.14 rad step short
    assert m["row_1_agrees_with_lab"] and m["row_2_agrees_with_lab"]
    assert m["row_4_unstable"] is False and m["row_4_q1_settled"] and m["row_4_q2_settled"]
    table = (tmp_path / "gain_sweep.md").read_text()
    assert "| 1 | 500/750, 500/750, 500/750 | insufficient torque to reach desired positions" in table
    assert "| 4 | 500/750, 30500/2600, 15000/1300 |" in table
    gains = np.load(tmp_path / "trajectory.npz")["gains"]
    assert gains.shape == (4, 3, 3) and gains[3, 2].tolist() == [750.0, 2600.0, 1300.0]  # row 4's kd per joint


def test_payload_holding_torque_matches_the_labs_estimate(tmp_path):
    """The lab's hand estimate: holding 30 kg at [2, 0, 1] takes 0.5(0.5 g) + 1.5(0.5 g) + 2(30 g) on q1."""
    report = runner.execute(load("arm-payload-tuned"), tmp_path, video=False)
    g = 9.81
    estimate = 0.5 * (0.5 * g) + 1.5 * (0.5 * g) + 2 * (30 * g) + 2 * (0.01 * g)  # the 10 g tool too
    assert report.metrics["target_1_hold_torque_q1_Nm"] == pytest.approx(estimate, rel=2e-3)
    # q2 carries the forearm and the payload: 0.5 (0.5 g) + 1 (30 g)
    assert report.metrics["target_1_hold_torque_q2_Nm"] == pytest.approx(0.5 * 0.5 * g + 30.01 * g, rel=2e-3)


def test_same_seed_same_metrics_to_the_bit(run_twice):
    a, b = run_twice("arm-pid")
    assert (a / "metrics.json").read_bytes() == (b / "metrics.json").read_bytes()
    ta, tb = np.load(a / "trajectory.npz"), np.load(b / "trajectory.npz")
    for key in ta.files:
        assert ta[key].tobytes() == tb[key].tobytes(), key


def test_parallel_sweep_equals_serial(tmp_path):
    sc = load("arm-gain-sweep", ["duration_s=3.0"])
    serial = sc.with_params(dataclasses.replace(sc.params, sweep=dataclasses.replace(sc.params.sweep, jobs=1)))
    (tmp_path / "p").mkdir()
    (tmp_path / "s").mkdir()
    runner.execute(sc, tmp_path / "p", video=False, jobs=2)
    runner.execute(serial, tmp_path / "s", video=False)
    assert (tmp_path / "p" / "metrics.json").read_bytes() == (tmp_path / "s" / "metrics.json").read_bytes()
