"""The episode and the run loop: timing from the model, derived quantities up to date for controllers,
divergence stops, world changes at their time, and stepping from outside equals the loop."""

import math

import mujoco
import numpy as np
import pytest

from dezniro.errors import ScenarioError, SimulationDiverged
from dezniro.kinematics.arm3 import Arm3
from dezniro.paths import ASSETS_DIR
from dezniro.sim import loop
from dezniro.sim.episode import Episode, WorldChange, substeps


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


def episode(model, duration_s, control_dt_s, observers=(), initial_state=None, changes=()):
    return Episode(model, mujoco.MjData(model), duration_s, control_dt_s, initial_state, observers, changes)


def test_control_period_must_be_a_multiple_of_the_timestep(arm_model):
    assert substeps(arm_model, 0.002) == 1
    assert substeps(arm_model, 0.01) == 5
    for bad in (0.003, 0.001, 0.0):
        with pytest.raises(ScenarioError, match="integer multiple"):
            substeps(arm_model, bad)


def test_ticks_substeps_and_observers(arm_model):
    ctrl, obs = Hold(), Count()
    ep = episode(arm_model, 1.0, 0.01, [obs])
    result = loop.run(ep, ctrl)
    assert result.ticks == 100 and ep.done and ep.tick == 100
    assert obs.calls == obs.expected == 101
    np.testing.assert_allclose(np.diff(ctrl.times), 0.01, atol=1e-12)
    assert math.isclose(ep.data.time, 1.0, abs_tol=1e-9)
    assert ctrl.mismatch < 1e-9, "controllers must see derived quantities of the current state"


def test_control_period_may_equal_the_timestep(arm_model):
    ctrl = Hold()
    loop.run(episode(arm_model, 0.1, 0.002), ctrl)
    assert len(ctrl.times) == 50 and ctrl.mismatch < 1e-9


def test_rk4_is_refused():
    model = mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "arm3" / "scene.xml"))
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    with pytest.raises(ScenarioError, match="RK4"):
        episode(model, 0.1, 0.002)


class NaNController(Hold):
    def __call__(self, data):
        return [float("nan")] * 3 if data.time > 0.2 else [0.0] * 3


def test_divergence_stops_the_run(arm_model):
    ep = episode(arm_model, 2.0, 0.002)
    with pytest.raises(SimulationDiverged, match="diverged"):
        loop.run(ep, NaNController())
    assert ep.data.time < 0.5, "the loop must stop soon after the bad state"


def start_bent(model, data, seed):
    data.qpos[:] = [0.3, 0.2, -0.1]


class Sine(Hold):
    def __call__(self, d):
        return [50 * math.sin(7 * d.time), 20 * math.cos(3 * d.time), 5.0]


def test_same_inputs_same_trajectory_to_the_bit(arm_model):
    def once():
        ep = episode(arm_model, 2.0, 0.002, initial_state=start_bent)
        loop.run(ep, Sine())
        return ep.data.qpos.tobytes() + ep.data.qvel.tobytes()

    assert once() == once()


def test_stepping_from_outside_equals_the_run_loop(arm_model):
    """A policy stepping the episode itself (as a dm_env environment or a viewer does) gets the same trajectory
    as the run loop, to the bit, and the episode says when it is done."""
    ep = episode(arm_model, 0.5, 0.01, initial_state=start_bent)
    loop.run(ep, Sine())
    expected = ep.data.qpos.tobytes() + ep.data.qvel.tobytes()
    ep2 = episode(arm_model, 0.5, 0.01, initial_state=start_bent)
    ep2.reset()
    sine = Sine()
    sine.reset(arm_model, ep2.data)
    steps = 0
    while not ep2.done:
        ep2.apply(sine(ep2.data))  # the two halves of step, as dm_control's Physics calls them
        ep2.integrate()
        steps += 1
    ep2.finish()
    assert steps == 50 and ep2.data.qpos.tobytes() + ep2.data.qvel.tobytes() == expected
    ep2.reset()  # and one tick at a time through step(command), as a policy does
    sine.reset(arm_model, ep2.data)
    while not ep2.done:
        ep2.step(sine(ep2.data))
    assert ep2.tick == 50 and ep2.data.qpos.tobytes() + ep2.data.qvel.tobytes() == expected


def test_reset_restarts_the_episode(arm_model):
    ep = episode(arm_model, 0.2, 0.002, initial_state=start_bent)
    loop.run(ep, Sine())
    first = ep.data.qpos.copy()
    loop.run(ep, Sine())
    assert ep.data.qpos.tobytes() == first.tobytes() and ep.tick == 100


def test_world_changes_happen_at_their_time(arm_model):
    seen = []
    ep = episode(arm_model, 0.1, 0.01, changes=[WorldChange(0.05, lambda d: seen.append(round(d.time, 9)))])
    loop.run(ep, Hold())
    assert seen == [0.05]


class Probe:
    """An in-loop observer recording what MjData held at each tick, to check the logger's replay against."""

    def reset(self, model, data, n_ticks):
        self.site, self.ncon = [], []

    def __call__(self, data):
        self.site.append(data.site_xpos[0].copy())
        self.ncon.append(data.ncon)


def test_logger_replay_equals_what_the_loop_saw(arm_model):
    from dezniro.sim.observers import TrajectoryLogger

    logger, probe = TrajectoryLogger(sites=("ee",)), Probe()
    # zero torque: the arm falls onto the floor, so contacts appear
    loop.run(episode(arm_model, 2.0, 0.002, [logger, probe]), Hold())
    arrays = logger.arrays()
    assert arrays["pos/ee"].tobytes() == np.array(probe.site).tobytes()
    assert arrays["ncon"].tolist() == probe.ncon and max(probe.ncon) > 0
    np.testing.assert_allclose(arrays["pos/ee"], Arm3().fk_many(arrays["qpos"]), atol=1e-9)
    assert arrays["time"][0] == 0.0 and arrays["time"][-1] == pytest.approx(2.0)


class Ramp:
    """Commands the tick number it saw (its time over the period) on every motor."""

    def reset(self, model, data):
        pass

    def __call__(self, data):
        return [round(data.time / 0.01) + 1.0] * 3


class Seen:
    """Records the controls the actuators hold after each command."""

    def reset(self, model, data, n_ticks):
        self.ctrl = []

    def __call__(self, data):
        self.ctrl.append(data.ctrl.copy())


@pytest.mark.parametrize("delay", [0, 1, 2, 5])
def test_a_command_delay_reaches_the_actuators_that_many_ticks_late(arm_model, delay):
    """Tick k's actuators hold the command of tick k - delay; the channel starts full of the first command
    (as if sent before the start)."""
    seen = Seen()
    ep = episode(arm_model, 0.2, 0.01, [seen])
    ep.command_delay_ticks = delay
    loop.run(ep, Ramp())
    applied = np.array(seen.ctrl)[:20, 0]  # the observers see each tick's controls after the command
    expected = [max(k - delay, 0) + 1.0 for k in range(20)]
    assert applied.tolist() == expected
    seen2 = Seen()
    ep.observers[:] = [seen2]
    loop.run(ep, Ramp())  # the run's reset empties the channel: the same run again
    assert np.array(seen2.ctrl)[:20, 0].tolist() == expected
