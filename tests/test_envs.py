"""Every simulated scenario as a dm_env environment (dm_control's rl.control.Environment over our episode)."""

from pathlib import Path

import dm_env
import mujoco
import numpy as np
import pytest

from dezniro import envs, runner
from dezniro.scenario import scenario_files
from dezniro.tasks import load

SIMULATED = [n for n in sorted(scenario_files()) if envs.episode_scenario(load(n)) is not None]


def test_every_task_that_simulates_has_a_scenario_here():
    """Every task with an episode to step (a sweep's: its video row) has a shipped scenario stepped here."""
    tasks = {load(n).common.task for n in SIMULATED}
    assert tasks == {"arm-targets", "arm-gain-sweep", "drive", "manipulate", "velocity", "torque", "example-hold"}


@pytest.mark.parametrize("name", SIMULATED)
def test_random_actions_within_spec_for_one_second_without_warnings(name):
    env = envs.load(name)
    spec = env.action_spec()
    model = env.physics.model.ptr
    assert isinstance(env, dm_env.Environment) and spec.shape == (model.nu,)
    np.testing.assert_array_equal(spec.minimum, model.actuator_ctrlrange[:, 0])
    np.testing.assert_array_equal(spec.maximum, model.actuator_ctrlrange[:, 1])
    ts = env.reset()
    assert ts.first() and set(ts.observation) == set(env.observation_spec())
    for group in env.task.built.episode.groups:
        assert f"{group}/qpos" in ts.observation and f"{group}/qvel" in ts.observation
    rng = np.random.default_rng(0)
    dt = env.control_timestep()
    for _ in range(round(1.0 / dt)):
        ts = env.step(rng.uniform(spec.minimum, spec.maximum))
        assert ts.reward == 0.0 and not ts.last()
    data = env.physics.data.ptr
    n = int(mujoco.mjtWarning.mjNWARNING)
    assert [data.warning[i].number for i in range(n)] == [0] * n
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()
    assert env.physics.data.time == pytest.approx(1.0)


@pytest.mark.parametrize("name", ["arm-pid", "brick-pass", "drive-prm", "wall-demolish", "table-wipe"])
def test_scripted_controller_through_the_environment_equals_run_scenario_to_the_bit(name, tmp_path):
    env = envs.load(name)
    ts, steps = envs.play_scripted(env)
    assert steps == env.task.built.episode.n_ticks
    arrays = env.task.built.logger.arrays()
    runner.execute(load(name), Path(tmp_path), video=False)
    ref = np.load(tmp_path / "trajectory.npz")
    for key in ("time", "qpos", "qvel", "qacc_warmstart", "ctrl"):
        assert ref[key].tobytes() == arrays[key].tobytes(), key
    assert ts.reward == 1.0 and ts.discount == 1.0, "run-scenario succeeds, so the terminal reward is 1"
    assert env.task.metrics["max_target_error_m" if name == "arm-pid" else "duration_s"] is not None


def test_reward_follows_the_scenarios_criteria():
    """arm-payload fails its criteria (as the lab found): the same scripted run through the environment ends
    with reward 0."""
    ts, _ = envs.play_scripted(envs.load("arm-payload"))
    assert ts.last() and ts.reward == 0.0


def test_the_environment_resets_to_the_same_start():
    env = envs.load("arm-pid")
    first = env.reset().observation["arm/qpos"].copy()
    for _ in range(100):
        env.step(np.zeros(3))
    np.testing.assert_array_equal(env.reset().observation["arm/qpos"], first)
