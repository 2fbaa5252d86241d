"""Step-response measures against the closed forms of a second-order system."""

import math
import re
import shutil

import mujoco
import numpy as np
import pytest
from scipy.integrate import quad

from dezniro.errors import ScenarioError
from dezniro.metrics.step_response import StepResponse, energy_growth, loop_energy, measure, row_classes
from dezniro.paths import SCENARIOS_DIR
from dezniro.tasks import load
from dezniro.tasks.gain_sweep import agrees, direction


def second_order(zeta, wn, t):
    wd = wn * math.sqrt(1 - zeta**2)
    return 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.7])
def test_underdamped_second_order(zeta):
    wn = 4.0
    t = np.linspace(0, 20, 200001)
    r = measure(t, second_order(zeta, wn, t), 1.0)
    assert r.overshoot_pct == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-3)
    assert r.settled and r.steady_state_error_rad == pytest.approx(0.0, abs=1e-6)
    # 2 % settling lies near the envelope estimate 4/(zeta wn) (always within it: envelope >= response).
    assert r.settling_time_s <= -math.log(0.02 * math.sqrt(1 - zeta**2)) / (zeta * wn) + 1e-3
    assert r.verdict().startswith("oscillatory" if zeta < 0.4 else "underdamped" if zeta < 0.69 else "well")


def test_first_order_rise_time_and_itae():
    tau = 0.5
    t = np.linspace(0, 10, 100001)
    y = 2.0 * (1 - np.exp(-t / tau))
    r = measure(t, y, 2.0)
    assert r.rise_time_s == pytest.approx(tau * math.log(9), rel=1e-3)  # 10 % to 90 %
    assert r.settling_time_s == pytest.approx(tau * math.log(50), rel=1e-3)
    assert r.itae_rad_s2 == pytest.approx(2.0 * tau**2, rel=1e-3)  # ∫ t · 2 e^{-t/τ} dt
    assert r.overshoot_pct < 1e-4  # only the final-value estimate (mean of the last 5 %) sits below the peak
    assert r.verdict() == "overdamped"


def test_droop_is_steady_state_error_not_overshoot():
    t = np.linspace(0, 10, 10001)
    y = 0.7 * (1 - np.exp(-t / 0.3))  # settles at 70 % of the step: a gravity droop
    r = measure(t, y, 1.0)
    assert r.steady_state_error_rad == pytest.approx(0.3, rel=1e-3)
    assert r.settled
    assert "30% steady-state error" in r.verdict()


def test_sustained_oscillation():
    t = np.linspace(0, 10, 10001)
    r = measure(t, 1 - np.cos(3 * t), 1.0)
    assert not r.settled and r.settling_time_s is None
    assert r.verdict().startswith("oscillatory, not settled")


# ---- a gain row's classes, and the loop energy that tells an unstable row from an oscillating one ----

def response(**kw):
    base = dict(step_rad=1.0, final_rad=1.0, overshoot_pct=1.0, rise_time_s=0.5, settling_time_s=1.0,
                steady_state_error_rad=0.0, itae_rad_s2=0.1, settled=True, tail_swing=0.0)
    base.update(kw)
    return StepResponse(**base)


@pytest.mark.parametrize("kw, expected", [
    ({}, ("good",)),
    ({"overshoot_pct": 10.0}, ("underdamped",)),
    ({"overshoot_pct": 40.0}, ("oscillatory",)),
    ({"settled": False, "tail_swing": 0.5, "settling_time_s": None}, ("oscillatory",)),
    ({"steady_state_error_rad": 0.05, "final_rad": 0.95}, ("droops",)),
    ({"steady_state_error_rad": 0.6, "final_rad": 0.4}, ("insufficient torque",)),
    ({"settling_time_s": 3.0}, ("slow",)),
    ({"settled": False, "tail_swing": 0.01, "settling_time_s": None}, ("slow",)),  # still creeping in
    ({"final_rad": math.nan}, ("unstable",)),
])
def test_row_classes_of_one_joint(kw, expected):
    assert row_classes([response(**kw)], slow_s=2.0) == expected


def test_row_classes_are_the_union_over_joints_worst_first():
    joints = [response(overshoot_pct=10.0), response(settling_time_s=3.0), response()]
    assert row_classes(joints, slow_s=2.0) == ("underdamped", "slow")
    assert row_classes(joints, slow_s=2.0, energy_grows=True)[0] == "unstable"
    assert row_classes(joints, slow_s=2.0, diverged=True) == ("unstable",)


def test_energy_growth_is_the_largest_rise_over_the_running_minimum():
    v = np.array([10.0, 6.0, 4.0, 5.0, 3.0, 3.5])  # falls by 7 overall; rises by 1 (4 -> 5) at most
    assert energy_growth(v, v_goal=0.0) == pytest.approx(1.0 / 10.0)
    assert energy_growth(np.array([5.0, 4.0, 3.0]), v_goal=1.0) == 0.0
    assert energy_growth(np.array([5.0, math.inf]), v_goal=0.0) == math.inf


@pytest.fixture(scope="session")  # built once a worker: xdist interleaves modules
def arm():
    from dezniro.scenes.asset import ModelConfig, build_spec
    return build_spec(ModelConfig("arm3/scene.xml")).compile()


def test_loop_energy_against_hand_computed_gravity_and_kinetic_energy(arm):
    """At home (the arm straight out along x) spinning about the base at 1 rad/s: V = m g z summed over the
    bodies + ½ I_z ω², with I_z by the parallel-axis theorem from the model file's numbers."""
    g = 9.81
    potential = g * (5.0 * 0.5 + 0.5 * 1.0 + 0.5 * 1.0 + 0.01 * 1.0)  # column, link1, link2, tool
    armature = 2.0
    i_z = 0.025 + armature + (0.0417 + 0.5 * 0.5**2) + (0.0417 + 0.5 * 1.5**2) + (1e-5 + 0.01 * 2.0**2)
    v = loop_energy(arm, np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0]]), [0.0, 0.0, 0.0], np.zeros(3), [1.0] * 3)
    assert v[0] == pytest.approx(potential + 0.5 * i_z, rel=1e-6)
    assert not arm.opt.enableflags & mujoco.mjtEnableBit.mjENBL_ENERGY  # the caller's model is left as it was


def test_loop_energy_spring_is_the_integral_of_the_saturated_torque(arm):
    kp, limit = [500.0, 30500.0, 0.0], [300.0, 1000.0, 500.0]
    goal = np.array([0.9, 0.1, 0.4])
    q = np.zeros((1, 3))
    rest = loop_energy(arm, q, np.zeros((1, 3)), [0.0] * 3, goal, limit)[0]
    spring = loop_energy(arm, q, np.zeros((1, 3)), kp, goal, limit)[0] - rest
    expected = sum(quad(lambda x, k=k, lim=lim: min(k * x, lim), 0.0, e)[0] for k, lim, e in zip(kp, limit, goal))
    assert spring == pytest.approx(expected, rel=1e-9)


def test_a_pd_loop_only_loses_energy_and_a_diverging_row_is_a_result(tmp_path, monkeypatch):
    """Physics: the lab's 500/0/750 row never gains loop energy. The same row on an arm without the motors'
    armature or torque limits is past the explicit controller's limit Kd·Δt/I < 2 (I ≈ 0.18 kg·m² on q2):
    it diverges, and the sweep records that as the row's result (unstable, when) instead of crashing."""
    from dezniro.scenes import asset
    from dezniro.tasks.arm import ArmTargetsTask
    from dezniro.tasks.base import run_row
    from dezniro.tasks.gain_sweep import row_arrays, row_scenario

    def _run_row(sc):  # one row as the runner runs it, and its arrays as the sweep measures them
        return row_arrays(sc, run_row(ArmTargetsTask(), sc))

    sweep = load("arm-gain-sweep", ["duration_s=3.0"])
    row = sweep.params.sweep.rows[7]
    arrays = _run_row(row_scenario(sweep, row))
    assert float(arrays["energy_growth"]) < 1e-9
    assert np.all(np.diff(arrays["energy_j"]) <= 1e-9 * arrays["energy_j"][0])

    bare = tmp_path / "arm3"
    shutil.copytree(asset.ASSETS_DIR / "arm3", bare)
    part = (bare / "part.xml").read_text().replace('armature="2.0"', 'armature="0"')
    part = re.sub(r' ctrlrange="[^"]*" forcerange="[^"]*"', "", part)
    (bare / "part.xml").write_text(part)
    monkeypatch.setattr(asset, "ASSETS_DIR", tmp_path)
    arrays = _run_row(row_scenario(sweep, row))
    diverged_s = float(arrays["diverged_s"])
    assert 0.0 < diverged_s < 3.0
    assert len(arrays["time"]) == round(3.0 / 0.002) + 1 and np.all(np.isfinite(arrays["qpos"]))
    measured = [measure(arrays["time"], arrays["qpos"][:, j], float(arrays["target/q_ref"][-1, j])) for j in range(3)]
    assert row_classes(measured, 2.0, diverged=True) == ("unstable",)


@pytest.mark.parametrize("measure,before,after,expected", [
    ("rise_time", 0.40, 0.20, "decrease"), ("rise_time", 0.40, 0.42, "small change"),
    ("rise_time", 0.40, 0.60, "increase"), ("overshoot", 0.0, 0.5, "small change"),
    ("overshoot", 16.0, 30.0, "increase"), ("overshoot", 16.0, 0.2, "decrease"),
    ("settling_time", 2.0, math.inf, "increase"), ("settling_time", math.inf, 2.0, "decrease"),
    ("settling_time", math.inf, math.inf, None), ("rise_time", None, 0.3, None),
    ("steady_state_error", 0.13, 3e-5, "eliminate"), ("steady_state_error", 0.13, 0.06, "decrease"),
    ("steady_state_error", 1e-9, 4e-4, "increase"), ("steady_state_error", 1e-9, 1e-12, "small change"),
])
def test_a_change_in_a_step_measure_is_named_as_table_2_names_it(measure, before, after, expected):
    assert direction(measure, before, after, 0.1) == expected


def test_an_eliminated_error_has_decreased_too():
    assert agrees("decrease", "eliminate") and agrees("eliminate", "eliminate")
    assert not agrees("eliminate", "decrease") and not agrees("small change", None)


@pytest.mark.parametrize("effects,key,why", [
    ("base = 9\nkp = { row = 2, rise_time = 'decrease', overshoot = 'increase', settling_time = 'small change', "
     "steady_state_error = 'decrease' }", "sweep.effects.base", "expected a row number 1..4"),
    ("base = 1\nkp = { row = 3, rise_time = 'decrease', overshoot = 'increase', settling_time = 'small change', "
     "steady_state_error = 'decrease' }", "sweep.effects.kp.row", "above the base row's"),
    ("base = 1\nkd = { row = 2, rise_time = 'decrease', overshoot = 'increase', settling_time = 'small change', "
     "steady_state_error = 'decrease' }", "sweep.effects.kd.row", "changes only kd"),
    ("base = 1\nkp = { row = 2, rise_time = 'faster', overshoot = 'increase', settling_time = 'small change', "
     "steady_state_error = 'decrease' }", "sweep.effects.kp.rise_time", "decrease"),
])
def test_table_2s_rows_must_raise_one_gain_alone(tmp_path, effects, key, why):
    """A row named for a gain's effect that is not the base with that gain raised (and nothing else) is a
    one-line error naming the key."""
    text = (SCENARIOS_DIR / "arm-gain-effects.toml").read_text()
    text = re.sub(r"\[sweep\.effects\].*?\n\n", f"[sweep.effects]\n{effects}\n\n", text, flags=re.S)
    path = tmp_path / "effects.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as err:
        load(str(path))
    message = str(err.value)
    assert "\n" not in message and key in message and why in message, message
