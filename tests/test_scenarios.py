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
    rows = 12  # the lab's 8 and the 4 its text adds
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
    """All four rows of the lab's Table 4 with per-joint gains, and the two of its text; the unloaded gains
    cannot hold the payload (the joint ends short by most of its step), the Kd = 0 row oscillates, the retuned
    row is stable; P doubled from the Kd = 0 row still oscillates, P halved cannot hold the payload."""
    report = runner.execute(load("arm-payload-sweep"), tmp_path, video=False)
    assert report.exit_code == 0, report.metrics.get("reason")
    m = report.metrics
    assert m["rows"] == 6
    assert m["row_5_agrees_with_lab"] and not m["row_5_q1_settled"]
    assert m["row_6_agrees_with_lab"] and m["row_6_q1_steady_state_error_rad"] > m["row_2_q1_steady_state_error_rad"]
    assert m["row_6_q1_steady_state_error_rad"] > 0.5  # most of the 1.14 rad step short
    assert m["row_1_q1_steady_state_error_rad"] > 0.5  # 30 kg against Kp = 500: most of a 1.14 rad step short
    assert m["row_1_agrees_with_lab"] and m["row_2_agrees_with_lab"]
    assert m["row_4_unstable"] is False and m["row_4_q1_settled"] and m["row_4_q2_settled"]
    table = (tmp_path / "gain_sweep.md").read_text()
    assert "| 1 | 500/750, 500/750, 500/750 | insufficient torque to reach desired positions" in table
    assert "| 4 | 500/750, 30500/2600, 15000/1300 |" in table
    gains = np.load(tmp_path / "trajectory.npz")["gains"]
    assert gains.shape == (6, 3, 3) and gains[3, 2].tolist() == [750.0, 2600.0, 1300.0]  # row 4's kd per joint


def test_the_labs_payload_findings_hold_in_mujoco(tmp_path):
    """The lab's joint error plots with 30 kg and the unloaded gains: joint 0 unaffected (its axis is vertical:
    gravity puts no torque on it), joint 1's error about twice joint 2's. Read from the trajectory here, against
    the metrics."""
    report = runner.execute(load("arm-payload"), tmp_path, video=False)
    m = report.metrics
    criteria = {c["metric"]: c["held"] for c in json.loads((tmp_path / "run.json").read_text())["criteria"]}
    assert criteria["held_joint_error_q0_rad"] and criteria["max_joint_error_ratio_q1_q2"]
    traj = np.load(tmp_path / "trajectory.npz")
    err = np.abs(traj["target/q_ref"] - traj["qpos"]).max(axis=0)
    assert m["max_joint_error_ratio_q1_q2"] == pytest.approx(err[1] / err[2])
    assert 1.5 < err[1] / err[2] < 2.5
    assert m["held_joint_error_q0_rad"] < 0.02 * m["held_joint_error_q1_rad"]  # q0 held while q1 droops
    # the unloaded arm on the same targets (the compared arm-pid) holds q0 too: the payload's effect on it is
    # its inertia in the moves, not a steady error
    assert m["baseline_held_joint_error_q0_rad"] < m["held_joint_error_q0_rad"] < 0.0175


def test_the_labs_table_2_measured(tmp_path):
    """Raising each gain alone from an overshooting row: the cells of Table 2 as MuJoCo shows them, checked
    here from the rows' own step measures (metrics.json) against the table's words, by hand."""
    report = runner.execute(load("arm-gain-effects"), tmp_path, video=False)
    assert report.exit_code == 0, report.metrics.get("reason")
    m = report.metrics
    for j in ("q0", "q1", "q2"):
        assert m[f"row_2_{j}_rise_time_s"] < m[f"row_1_{j}_rise_time_s"]  # Kp up: faster rise ...
        assert m[f"row_2_{j}_overshoot_pct"] > m[f"row_1_{j}_overshoot_pct"] + 1  # ... more overshoot
        assert m[f"row_3_{j}_overshoot_pct"] > m[f"row_1_{j}_overshoot_pct"] + 1  # Ki up: more overshoot
        assert m[f"row_4_{j}_overshoot_pct"] < m[f"row_1_{j}_overshoot_pct"] - 1  # Kd up: less overshoot ...
        assert m[f"row_4_{j}_settling_time_s"] < m[f"row_1_{j}_settling_time_s"]  # ... settles sooner
        assert m[f"row_4_{j}_rise_time_s"] > 1.1 * m[f"row_1_{j}_rise_time_s"]  # but rises slower: not "minor"
    for j in ("q1", "q2"):  # the joints gravity loads: Ki takes the droop away, Kp halves it
        assert abs(m[f"row_3_{j}_steady_state_error_rad"]) < 0.1 * abs(m[f"row_1_{j}_steady_state_error_rad"])
        assert abs(m[f"row_2_{j}_steady_state_error_rad"]) < 0.9 * abs(m[f"row_1_{j}_steady_state_error_rad"])
    assert abs(m["row_1_q0_steady_state_error_rad"]) < 1e-6  # q0 has no droop to take away
    assert m["effect_kp_rise_time_agreeing_joints"] == 3 and m["effect_kd_overshoot_agreeing_joints"] == 3
    assert m["effect_kd_rise_time_agreeing_joints"] == 0
    assert m["effect_ki_steady_state_error_agreeing_joints"] == 2
    assert m["effects_judged"] == 12
    table = (tmp_path / "gain_effects.md").read_text()
    assert "| kd (row 4: 50/0/20) | overshoot | decrease |" in table and "3 of 3 joints" in table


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
