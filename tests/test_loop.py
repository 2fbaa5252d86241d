"""The step loop: timing from the model, derived quantities up to date for controllers, divergence stops."""

import math

import mujoco
import numpy as np
import pytest

from dezniro.kinematics.arm3 import Arm3
from dezniro.errors import ScenarioError, SimulationDiverged
from dezniro.paths import ASSETS_DIR
from dezniro.sim import loop


class Hold:
    """Zero torque; records what it saw."""

    def __init__(self):
        self.times = []
        self.mismatch = 0.0

    def reset(self, model, data):
        self.site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee")

    def __call__(self, data):
        self.times.append(data.time)
        # The site pose the controller reads must be that of the current qpos (mj_step1 ran first).
        self.mismatch = max(self.mismatch, float(np.abs(data.site_xpos[self.site] - Arm3().fk(data.qpos)).max()))
        return [0.0, 0.0, 0.0]


class Count:
    def reset(self, model, data, n_ticks):
        self.expected = n_ticks
        self.calls = 0

    def __call__(self, data):
        self.calls += 1


def test_control_period_must_be_a_multiple_of_the_timestep(arm_model):
    assert loop.substeps(arm_model, 0.002) == 1
    assert loop.substeps(arm_model, 0.01) == 5
    for bad in (0.003, 0.001, 0.0):
        with pytest.raises(ScenarioError, match="integer multiple"):
            loop.substeps(arm_model, bad)


def test_ticks_substeps_and_observers(arm_model):
    data = mujoco.MjData(arm_model)
    ctrl, obs = Hold(), Count()
    result = loop.run(arm_model, data, ctrl, [obs], duration_s=1.0, control_dt_s=0.01)
    assert result.ticks == 100
    assert obs.calls == obs.expected == 101
    np.testing.assert_allclose(np.diff(ctrl.times), 0.01, atol=1e-12)
    assert math.isclose(data.time, 1.0, abs_tol=1e-9)
    assert ctrl.mismatch < 1e-9, "controllers must see derived quantities of the current state"


def test_rk4_is_refused(arm_model):
    model = mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "arm3" / "scene.xml"))
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    with pytest.raises(ScenarioError, match="RK4"):
        loop.run(model, mujoco.MjData(model), Hold(), [], 0.1, 0.002)


class NaNController(Hold):
    def __call__(self, data):
        return [float("nan")] * 3 if data.time > 0.2 else [0.0] * 3


def test_divergence_stops_the_run(arm_model):
    data = mujoco.MjData(arm_model)
    with pytest.raises(SimulationDiverged, match="diverged"):
        loop.run(arm_model, data, NaNController(), [], duration_s=2.0, control_dt_s=0.002)
    assert data.time < 0.5, "the loop must stop soon after the bad state"


def test_same_inputs_same_trajectory_to_the_bit(arm_model):
    def once():
        data = mujoco.MjData(arm_model)
        data.qpos[:] = [0.3, 0.2, -0.1]

        class Sine(Hold):
            def __call__(self, d):
                return [50 * math.sin(7 * d.time), 20 * math.cos(3 * d.time), 5.0]

        loop.run(arm_model, data, Sine(), [], duration_s=2.0, control_dt_s=0.002)
        return data.qpos.tobytes() + data.qvel.tobytes()

    assert once() == once()


class Probe:
    """An in-loop observer recording what MjData held at each tick, to check the logger's replay against."""

    def reset(self, model, data, n_ticks):
        self.site, self.ncon = [], []

    def __call__(self, data):
        self.site.append(data.site_xpos[0].copy())
        self.ncon.append(data.ncon)


def test_logger_replay_equals_what_the_loop_saw(arm_model):
    from dezniro.sim.observers import TrajectoryLogger

    data = mujoco.MjData(arm_model)
    logger, probe = TrajectoryLogger(sites=("ee",)), Probe()

    class Fall(Hold):  # zero torque: the arm falls onto the floor, so contacts appear
        pass

    loop.run(arm_model, data, Fall(), [logger, probe], duration_s=2.0, control_dt_s=0.002)
    arrays = logger.arrays()
    assert arrays["pos/ee"].tobytes() == np.array(probe.site).tobytes()
    assert arrays["ncon"].tolist() == probe.ncon and max(probe.ncon) > 0
    np.testing.assert_allclose(arrays["pos/ee"], Arm3().fk_many(arrays["qpos"]), atol=1e-9)
    assert arrays["time"][0] == 0.0 and arrays["time"][-1] == pytest.approx(2.0)
