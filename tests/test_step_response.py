"""Step-response measures against the closed forms of a second-order system."""

import math

import numpy as np
import pytest

from dezniro.metrics.step_response import measure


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
