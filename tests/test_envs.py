"""Every simulated scenario as a dm_env environment (dm_control's rl.control.Environment over our episode)."""

import unittest
from pathlib import Path

import dm_env
import dm_env.test_utils
import mujoco
import numpy as np
import pytest

from dezniro import envs, runner
from dezniro.scenario import scenario_files
from dezniro.tasks import TASKS, load, task_of
from dezniro.tasks.base import HEADLESS
from dezniro.tasks.torque import TABLE_TIMESTEP_S

def _unreachable_by_design(name):
    """A scenario whose point is that a pose is out of reach: its run ends before anything moves."""
    return any(c.metric == "unreachable" for c in load(name).common.success)


SIMULATED = [n for n in sorted(scenario_files())
             if envs.episode_scenario(load(n)) is not None and not _unreachable_by_design(n)]
UNREACHABLE = [n for n in sorted(scenario_files()) if _unreachable_by_design(n)]


@pytest.mark.parametrize("name", UNREACHABLE)
def test_a_scenario_out_of_reach_has_no_episode_to_step_and_says_why(name):
    """brick-pass-lab-handover ends before anything moves: an environment of it is refused with the pose
    and its residual, one line."""
    from dezniro.errors import UnreachablePose

    with pytest.raises(UnreachablePose) as err:
        envs.load(name)
    assert "\n" not in str(err.value) and "residual" in str(err.value)


def test_every_task_that_simulates_has_a_scenario_here():
    """Every task with an episode to step (a sweep's: its video row) has a shipped scenario stepped here."""
    tasks = {load(n).common.task for n in SIMULATED}
    assert tasks == {"arm-targets", "arm-gain-sweep", "drive", "manipulate", "fetch", "velocity", "torque", "example-hold"}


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
    sc = load(name)
    runner.execute(task_of(sc).for_agent(sc), Path(tmp_path), video=False)  # what the environment steps
    ref = np.load(tmp_path / "trajectory.npz")
    for key in ("time", "qpos", "qvel", "qacc_warmstart", "ctrl"):
        assert ref[key].tobytes() == arrays[key].tobytes(), key
    assert ts.reward == 1.0 and ts.discount == 1.0, "run-scenario succeeds, so the terminal reward is 1"
    assert env.task.metrics["max_target_error_m" if name == "arm-pid" else "duration_s"] is not None


def test_an_agent_drives_a_torque_arms_seven_motors_every_physics_step():
    """A torque scenario runs its law inside MuJoCo (switches and a feed-forward an agent could not use); its
    environment is the same scenario on the Python law's seven motors, deciding every physics step, so that
    every action is a bounded joint torque [N·m]."""
    env = envs.load("table-wipe")
    model = env.physics.model.ptr
    assert load("table-wipe").params.force.law == "mujoco"
    assert env.control_timestep() == pytest.approx(model.opt.timestep) == pytest.approx(TABLE_TIMESTEP_S)
    arm = [model.actuator(f"left/{j}").id for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
    assert model.nu == len(env.task.built.episode.groups["left_arm"]) + 11 and model.actuator_ctrllimited.all()
    np.testing.assert_array_equal(env.action_spec().maximum[arm], [50.0] * 4 + [15.0] * 3)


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


# --- the clients users use: dm_env's own conformance mixin, Gymnasium's check_env ------------------------------

ONE_OF_EACH_KIND = {"arm-targets": "arm-pid", "arm-gain-sweep": "arm-gain-sweep", "drive": "drive-prm",
                    "manipulate": "brick-pass", "fetch": "fetch-brick", "velocity": "velocity-circle", "torque": "table-wipe",
                    "example-hold": "example-hold"}


def test_one_of_each_kind_covers_every_task_that_simulates():
    assert {load(n).common.task for n in SIMULATED} == set(ONE_OF_EACH_KIND)
    assert all(load(n).common.task == kind for kind, n in ONE_OF_EACH_KIND.items())


@pytest.mark.parametrize("name", sorted(ONE_OF_EACH_KIND.values()))
def test_the_specs_are_there_before_the_first_reset_and_unchanged_by_it(name):
    """dm_env's contract (and shimmy's, which reads them in its constructor): every spec from construction."""
    env = envs.load(name)
    before = (env.observation_spec(), env.action_spec(), env.reward_spec(), env.discount_spec())
    ts = env.reset()
    assert (env.observation_spec(), env.action_spec(), env.reward_spec(), env.discount_spec()) == before
    for key, spec in before[0].items():
        spec.validate(ts.observation[key])


def _mixin_case(name: str) -> type:
    class Conformance(dm_env.test_utils.EnvironmentTestMixin, unittest.TestCase):
        def make_object_under_test(self):
            return envs.load(name)

    Conformance.__name__ = Conformance.__qualname__ = f"TestDmEnvConformance_{name.replace('-', '_')}"
    return Conformance


for _name in sorted(ONE_OF_EACH_KIND.values()):  # dm_env's own tests (reset, step, specs), one class a kind
    globals()[f"TestDmEnvConformance_{_name.replace('-', '_')}"] = _mixin_case(_name)


GYM = sorted(n for n in ONE_OF_EACH_KIND.values() if n != "arm-gain-sweep")  # a sweep's episode is dm_env's


@pytest.mark.parametrize("normalize", [False, True])
@pytest.mark.parametrize("name", GYM)
def test_gymnasium_make_and_check_env_on_every_task_kind(name, normalize):
    """Gymnasium's own checker passes; a random rollout stays in the observation space; normalised actions
    map [-1, 1] onto the actuators' control ranges."""
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(f"dezniro/{name}-v0", normalize_actions=normalize)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    for _ in range(10):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs) and reward == 0.0 and not (terminated or truncated)
    space = env.action_space
    if normalize:
        assert (space.low == -1.0).all() and (space.high == 1.0).all()
        env.step(np.ones(space.shape))
        ctrl = env.unwrapped.dm.physics.data.ctrl
        np.testing.assert_allclose(ctrl, env.unwrapped.dm.physics.model.actuator_ctrlrange[:, 1])
    else:
        np.testing.assert_array_equal(space.high, env.unwrapped.dm.physics.model.actuator_ctrlrange[:, 1])
    env.close()


def test_gymnasium_episode_ends_at_the_time_limit_with_the_scenarios_reward():
    """The scenario's own controller through the Gymnasium environment: truncated at duration_s (a time
    limit, not a terminal state), reward 1.0 on the last step exactly when run-scenario succeeds, the metrics
    in info; reset(seed) starts the same state each time."""
    import gymnasium

    env = gymnasium.make("dezniro/Scenario-v0", scenario="example-hold")
    first, _ = env.reset(seed=5)
    again, _ = env.reset(seed=5)
    assert all(np.array_equal(first[k], again[k]) for k in first)
    dm = env.unwrapped.dm
    controller = dm.task.built.controller()
    controller.reset(dm.physics.model.ptr, dm.task.episode.data)
    steps, done = 0, False
    while not done:
        _, reward, terminated, truncated, info = env.step(np.asarray(controller(dm.task.episode.data)))
        steps, done = steps + 1, terminated or truncated
    assert truncated and not terminated and steps == dm.task.built.episode.n_ticks
    ours = runner.run_task(TASKS["example-hold"], load("example-hold"), HEADLESS).metrics
    assert reward == 1.0 and info["metrics"] == ours, "the same measurement as run-scenario's, which succeeds"
