"""PID saturation and anti-windup, minimum-jerk references, and closed-loop behaviour in MuJoCo."""

import mujoco
import numpy as np

from dezniro.control.pid import JointPid, PidGains
from dezniro.control.trajectory import Segment, minimum_jerk, piecewise_reference
from dezniro.runner import run_task
from dezniro.tasks import load
from dezniro.tasks.arm import ArmTargetsTask
from dezniro.tasks.base import HEADLESS, simulate


def _pid(kp=10.0, ki=0.0, kd=0.0, ilim=1.0, tlim=100.0):
    return JointPid(PidGains(kp=(kp,), ki=(ki,), kd=(kd,), integral_limit=(ilim,)), [tlim], dt_s=0.01)


def test_pid_terms_and_saturation():
    pid = _pid(kp=10.0, kd=2.0, tlim=100.0)
    assert pid([0.0], [1.0], [0.5], [0.0], None) == [10.0 * 0.5 - 2.0 * 1.0]
    assert pid([0.0], [0.0], [50.0], [0.0], None) == [100.0]
    assert pid([0.0], [0.0], [-50.0], [0.0], None) == [-100.0]
    assert pid([0.0], [0.0], [0.0], [0.0], [250.0]) == [100.0], "feedforward is saturated too"


def test_integral_is_clamped():
    pid = _pid(kp=0.0, ki=1.0, ilim=0.05, tlim=1e9)
    for _ in range(1000):
        pid([0.0], [0.0], [1.0], [0.0], None)
    assert pid.integral == [0.05]


def test_integral_stops_while_saturated():
    pid = _pid(kp=1000.0, ki=1.0, ilim=10.0, tlim=1.0)
    for _ in range(100):
        pid([0.0], [0.0], [1.0], [0.0], None)  # saturated upward with a positive error: no windup
    assert pid.integral == [0.0]
    pid([0.0], [0.0], [-1e-4], [0.0], None)  # unsaturated now: integrates again
    assert pid.integral[0] < 0.0


def test_minimum_jerk_boundary_conditions_and_derivatives():
    q0, q1, T = np.array([0.0, 1.0]), np.array([2.0, -1.0]), 2.0
    t = np.linspace(0, T, 2001)
    q, qd, qdd = minimum_jerk(q0, q1, T, t)
    np.testing.assert_allclose(q[0], q0)
    np.testing.assert_allclose(q[-1], q1)
    np.testing.assert_allclose(qd[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(qdd[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.gradient(q, t, axis=0)[5:-5], qd[5:-5], atol=1e-5)
    np.testing.assert_allclose(np.gradient(qd, t, axis=0)[5:-5], qdd[5:-5], atol=1e-4)
    np.testing.assert_allclose(qd[1000], 1.875 * (q1 - q0) / T)  # peak speed 15/8 of the mean


def test_piecewise_reference_holds_each_goal():
    home = np.zeros(1)
    segs = [Segment(np.array([1.0]), 1.0, 1.0), Segment(np.array([3.0]), 0.0, 1.0)]
    t = np.array([0.0, 1.5, 2.0, 2.5, 10.0])
    q, qd, _ = piecewise_reference(home, segs, t)
    np.testing.assert_allclose(q[:, 0], [0.0, 1.0, 3.0, 3.0, 3.0])
    np.testing.assert_allclose(qd[:, 0], 0.0)


def test_pd_static_droop_equals_gravity_over_kp():
    """Closed loop in MuJoCo: with Ki = 0 the held error is tau_gravity / Kp, tau from MuJoCo's qfrc_bias."""
    sc = load("arm-pid", ["duration_s=16.0", "targets.xyz_m=[[1.0, 1.0, 2.0]]", "targets.move_s=2.0",
                          "targets.hold_s=14.0"])
    setup = ArmTargetsTask().build(sc)
    arrays = simulate(setup, sc, HEADLESS)
    model, data = setup.episode.model, setup.episode.data
    error = setup.state.q_ref[-1] - arrays["qpos"][-1]
    mujoco.mj_forward(model, data)
    kp = np.array(sc.params.controller.kp)
    np.testing.assert_allclose(kp * error, data.qfrc_bias, atol=1e-3)
    assert np.abs(data.qvel).max() < 1e-4


def test_integral_action_removes_the_droop():
    sc = load("arm-pid", ["duration_s=20.0", "targets.xyz_m=[[1.0, 1.0, 2.0]]", "targets.move_s=2.0",
                          "targets.hold_s=18.0", "controller.ki=[200.0, 200.0, 200.0]"])
    result = run_task(ArmTargetsTask(), sc, HEADLESS)
    pd_only = run_task(ArmTargetsTask(), load("arm-pid", ["duration_s=20.0", "targets.xyz_m=[[1.0, 1.0, 2.0]]",
                                                         "targets.move_s=2.0", "targets.hold_s=18.0"]), HEADLESS)
    assert result.metrics["target_1_error_m"] < 1e-3 < pd_only.metrics["target_1_error_m"]
