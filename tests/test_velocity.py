"""Velocity control of one arm: bad input, unreachable poses, limits, and controllers that only read."""

import json
import re
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from dezniro.paths import SCENARIOS_DIR
from dezniro.runner import run_task
from dezniro.tasks import load
from dezniro.tasks.base import HEADLESS
from dezniro.tasks.velocity import VelocityTask

EXE = [sys.executable, "-m", "dezniro.cli"]
CIRCLE = (SCENARIOS_DIR / "velocity-circle.toml").read_text()


def bad(tmp_path, pattern, new, text=CIRCLE):
    changed, n = re.subn(pattern, new, text, count=1, flags=re.MULTILINE)
    assert n == 1, pattern
    path = tmp_path / "bad.toml"
    path.write_text(changed)
    proc = subprocess.run([*EXE, str(path), "--no-video", "--out", str(tmp_path / "o")], capture_output=True,
                          text=True, timeout=300)
    return proc


@pytest.mark.parametrize("pattern,new,key", [
    (r"^epsilon = 1e-10$", "epsilon = 0.0", "controller.epsilon"),
    (r"^epsilon = 1e-10$", "epsilon = -1e-3", "controller.epsilon"),
    (r"^radius_m = 0.05 .*$", "radius_m = 0.0", "reference.radius_m"),
    (r"^twist_dt_s = 0.01$", "twist_dt_s = 0.0", "controller.twist_dt_s"),
    (r"^rpy = \[-3.14159265, 0.0, 3.14159265\]$", "rpy = [0.0, 3.14]", "reference.rpy"),
    (r'^kind = "pinv"$', 'kind = "pinv"\nsecondary = "elbow"\nobstacle = "ghost"', "controller.obstacle"),
])
def test_bad_input_is_one_line_naming_the_key(tmp_path, pattern, new, key):
    proc = bad(tmp_path, pattern, new)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr and f"key '{key}" in lines[0] and "bad.toml" in lines[0]


def test_a_pose_out_of_reach_stops_the_run_before_anything_moves(tmp_path):
    proc = bad(tmp_path, r"^xyz_m = \[0.75, 0.1, 1.23\] .*$", "xyz_m = [1.6, 0.1, 1.23]")
    assert proc.returncode == 1, proc.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["unreachable"] is True and m["success"] is False
    assert re.search(r"residual \d+\.\d cm and \d+\.\d°", m["reason"])
    assert not (tmp_path / "o" / "trajectory.npz").exists(), "nothing was simulated"


def test_speed_limits_clamp_and_are_counted():
    """A circle in 0.4 s asks for far more than the joints' speed limits: the commands are scaled to the
    limits (never beyond) and the clamped ticks counted."""
    sc = load("velocity-circle", ["reference.circle_s=0.4", "duration_s=4.0"])
    task = VelocityTask()
    setup = task.build(sc)
    from dezniro.tasks.base import simulate

    arrays = simulate(setup, sc, HEADLESS)
    m = task.measure(sc.params, setup.state, arrays).metrics.flat()
    model = setup.episode.model
    acts = [model.actuator(a).id for a in setup.episode.groups["left_arm"]]
    limits = np.abs(model.actuator_ctrlrange[acts]).min(axis=1)
    assert m["clamped_ticks"] > 10
    assert np.all(np.abs(arrays["ctrl"][:, acts]) <= limits + 1e-12)


@pytest.mark.parametrize("name", ["velocity-elbow-avoid", "velocity-circle-mink", "velocity-watchdog"])
def test_controllers_only_read_the_state(name):
    """A controller call leaves MjData exactly as it found it."""
    sc = load(name)
    setup = VelocityTask().build(sc)
    ep = setup.episode
    ep.reset()
    controller = setup.controller()
    controller.reset(ep.model, ep.data)
    ep.run_ticks(controller, 250)  # past the sphere's appearance and the command stop
    before = mujoco.MjData(ep.model)
    mujoco.mj_copyData(before, ep.model, ep.data)
    controller(ep.data)
    for field in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart", "mocap_pos", "xpos", "site_xpos", "qfrc_bias"):
        assert np.array_equal(getattr(before, field), getattr(ep.data, field)), field


def test_the_null_space_is_why_the_hand_holds():
    """The same elbow escape with and without the projector: the elbow gets away in both, the hand stays put
    only with it (the lab's point, measured)."""
    with_n = run_task(VelocityTask(), load("velocity-elbow-avoid"), HEADLESS).metrics
    without = run_task(VelocityTask(), load("velocity-elbow-no-projection"), HEADLESS).metrics
    assert with_n["elbow_clearance_gain_m"] > 0.05 and without["elbow_clearance_gain_m"] > 0.05
    assert with_n["hand_moved_mm"] < 1.0 < 10 * with_n["hand_moved_mm"] < without["hand_moved_mm"]


def test_the_other_arm_holds_still():
    m = run_task(VelocityTask(), load("velocity-circle"), HEADLESS).metrics
    assert m["other_arm_drift_m"] < 1e-4


# velocity-noise is left out: every metric it has is the servos' response to the sensor's noise, which the
# step size shapes (its position error is 1.29 mm RMS at 5 ms discrete and 1.03 mm at 2 ms implicitfast)
VELOCITY_SCENARIOS = sorted(p.stem for p in SCENARIOS_DIR.glob("velocity-*.toml") if p.stem != "velocity-noise")


@pytest.mark.parametrize("name", VELOCITY_SCENARIOS)
def test_the_5_ms_discrete_step_gives_the_2_ms_results(name):
    """The velocity scenes step at 5 ms with MuJoCo's discrete integrator: every scenario's verdict and metrics
    are those of the table scene's own 2 ms implicitfast step, to a tenth of a millimetre (5 % for the larger
    errors), a twentieth of a degree, and the same clamped ticks, lifts and contacts. Two measure the servos'
    transients, which the step size does shape: the TCP speed error (its RMS within 0.5 mm/s; measured 0.2)
    and the ticks spent at a joint limit's margin (within 5 %; pick-behind's 407 are 390)."""
    sc = load(name)
    assert (sc.params.physics.timestep_s, sc.params.physics.integrator) == (0.005, "discrete")
    fine = run_task(VelocityTask(), load(name, ["physics.timestep_s=0.002", "physics.integrator='implicitfast'"]),
                    HEADLESS)
    coarse = run_task(VelocityTask(), sc, HEADLESS)
    a, b = fine.metrics, coarse.metrics
    assert a.keys() == b.keys()
    compared = 0
    for key, va in a.items():
        vb = b[key]
        if isinstance(va, bool) or va is None or isinstance(va, str):
            assert va == vb, key
        elif key == "limit_ticks":
            assert vb == pytest.approx(va, rel=0.05), key
        elif isinstance(va, int):
            assert va == vb, key  # clamped ticks, lifts, contacts
        elif key.endswith("_m_s"):
            assert vb == pytest.approx(va, abs=5e-4, rel=0.05), key
        elif key.endswith("_deg"):
            assert vb == pytest.approx(va, abs=0.05, rel=0.05), key
        elif key.endswith(("_m", "_mm")):
            scale = 1e3 if key.endswith("_mm") else 1.0
            assert vb == pytest.approx(va, abs=1e-4 * scale, rel=0.05), key
        else:
            continue
        compared += 1
    assert compared >= 10


def test_the_arm_only_model_puts_the_hand_where_the_whole_world_does():
    """mink solves on the world with one arm's seven joints only: for the same seven angles (random, within
    the joints' ranges) its TCP pose is the whole world's to 1e-12, and its hand Jacobian over the seven the
    whole world's columns of them."""
    from dezniro.robots.denir import DenirConfig, arm_only_model, joint_dof_indices, joint_qpos_indices
    from dezniro.scenes import table
    from dezniro.scenes.objects import ObjectsConfig

    spec = table.build(DenirConfig(arms="velocity"), ObjectsConfig()).spec
    full = spec.compile()
    arm = arm_only_model(spec, "left")
    assert arm.nv == 7 and arm.nu == 0
    rng = np.random.default_rng(3)
    df, da = mujoco.MjData(full), mujoco.MjData(arm)
    qf, qa = joint_qpos_indices(full, "left"), joint_qpos_indices(arm, "left")
    lo, hi = arm.jnt_range.T
    site_f, site_a = full.site("left/tcp").id, arm.site("left/tcp").id
    jf, ja = np.zeros((6, full.nv)), np.zeros((6, arm.nv))
    for _ in range(20):
        q = rng.uniform(lo, hi)
        df.qpos[qf], da.qpos[qa] = q, q
        mujoco.mj_forward(full, df)
        mujoco.mj_forward(arm, da)
        np.testing.assert_allclose(da.site_xpos[site_a], df.site_xpos[site_f], atol=1e-12)
        np.testing.assert_allclose(da.site_xmat[site_a], df.site_xmat[site_f], atol=1e-12)
        mujoco.mj_jacSite(full, df, jf[:3], jf[3:], site_f)
        mujoco.mj_jacSite(arm, da, ja[:3], ja[3:], site_a)
        np.testing.assert_allclose(ja[:, joint_dof_indices(arm, "left")], jf[:, joint_dof_indices(full, "left")],
                                   atol=1e-12)


def test_a_twist_from_noisy_positions_amplifies_the_noise_by_one_over_dt():
    """The lab's remark, measured: the held hand's velocity jitter grows in proportion to the position noise
    sigma (the same seeded readings, scaled: the loop is linear for small sigma), and as 1/dt of the twist's
    finite difference: over a 5x range of dt the jitter changes 5x or more while jitter*dt/sigma stays within
    1.5x. The first-order prediction with a servo that realises each command within its tick,
    (sigma/dt)*sqrt(6/(2 - a)) with a = control tick/dt, bounds it from above (the servo lags). Without noise
    the held hand does not move at all."""
    import math

    from dezniro import runner
    from dezniro.tasks import load

    def jitter(sigma, dt):
        overrides = [f"sensor.position_noise_m={sigma}", f"controller.twist_dt_s={dt}"]
        return runner.evaluate(load("velocity-noise", overrides))["hand_velocity_noise_m_s"]

    assert jitter(0.0, 0.01) == 0.0
    gains = {}
    for dt in (0.01, 0.02, 0.05):
        one, two = jitter(0.00002, dt), jitter(0.00004, dt)
        assert two == pytest.approx(2 * one, rel=1e-4)  # linear in sigma (to 5e-6: J moves with q)
        gains[dt] = one * dt / 0.00002
        assert gains[dt] < math.sqrt(6 / (2 - 0.01 / dt))  # below the instant-servo prediction
    assert jitter(0.00002, 0.01) > 5 * jitter(0.00002, 0.05)
    assert max(gains.values()) < 1.5 * min(gains.values())  # jitter ~ sigma/dt


def test_velocity_control_oscillates_under_a_command_delay_where_position_control_only_lags():
    """The lab's figure, on velocity-circle's circle: the twist law over one tick through the velocity servos
    closes its loop through the command channel, so one tick of delay makes it oscillate against the speed
    limits; the same law's joint reference through the position servos (the loop closed inside the servos)
    only lags, and keeps the circle's shape."""
    from dezniro import runner
    from dezniro.tasks import load

    def run(kind, delay):
        return runner.evaluate(load("velocity-circle", [f'controller.kind="{kind}"', f"command_delay_ticks={delay}"]))

    v0, v1 = run("pinv", 0), run("pinv", 1)
    p0, p1, p5 = run("position", 0), run("position", 1), run("position", 5)
    assert v0["position_error_rms_m"] < 1e-4 and v0["clamped_ticks"] == 0
    assert v1["position_error_rms_m"] > 100 * v0["position_error_rms_m"] and v1["clamped_ticks"] > 100
    assert v1["hand_velocity_noise_m_s"] > 10 * p5["hand_velocity_noise_m_s"]
    assert p0["position_error_rms_m"] < p1["position_error_rms_m"] < p5["position_error_rms_m"] < 0.025
    assert p1["position_error_rms_m"] < 1.5 * p0["position_error_rms_m"]
    for m in (p0, p1, p5):
        assert m["radial_error_max_m"] < 0.001  # the circle drawn, late


def test_the_position_kind_draws_its_reference_with_the_twist_laws_joint_angles():
    """Without delay the position servos' joint reference is the twist law's integrated motion: its hand
    poses (FK of the reference, an independent check through MuJoCo's kinematics) lie on the circle."""
    import mujoco
    import numpy as np

    from dezniro.tasks import load
    from dezniro.tasks.velocity import VelocityTask

    sc = load("velocity-circle", ['controller.kind="position"'])
    built = VelocityTask().build(sc)
    ref = built.controllers["left_arm"]
    model = built.episode.model
    data = mujoco.MjData(model)
    qadr = [model.jnt_qposadr[model.joint(f"left/{j}").id] for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
    centre = np.array([0.75, 0.1, 1.23])
    radial = []
    for k in range(len(ref.refs)):
        t = k * sc.params.control_dt_s
        if 3.2 <= t <= 10.8:  # on the circle (after the 3 s move, before the turn ends)
            data.qpos[qadr] = ref.refs[k]
            mujoco.mj_kinematics(model, data)
            p = data.site("left/tcp").xpos
            radial.append(abs(np.hypot(p[0] - centre[0], p[1] - centre[1]) - 0.05))
    assert max(radial) < 1e-3


def test_the_pseudoinverse_solves_the_same_where_scipys_layout_is_not_found(monkeypatch):
    """twist._flapack falls back to SciPy's own import when its compiled module is not where this SciPy keeps
    it (another build): the same dposv, the same pseudoinverse to the bit."""
    import importlib.util
    import sys

    from dezniro.kinematics import twist

    j = np.random.default_rng(9).normal(size=(6, 7))
    expected = twist.dpinv(j, 1e-3)
    real_find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "scipy" else real_find_spec(name, *a))
    monkeypatch.delitem(sys.modules, "scipy.linalg._flapack", raising=False)
    monkeypatch.setattr(twist, "_LAPACK", [])
    again = twist.dpinv(j, 1e-3)
    from scipy.linalg.lapack import dposv

    assert twist._dposv() is dposv and again.tobytes() == expected.tobytes()
