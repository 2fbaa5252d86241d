"""Bad scenario input: one line naming the file, the key and what was expected."""

import re

import pytest

from dezniro.errors import DezniroError, ModelError, ScenarioError, UnreachablePose
from dezniro.paths import SCENARIOS_DIR
from dezniro.scenario import scenario_files
from dezniro.tasks import load

BASE = (SCENARIOS_DIR / "arm-pid.toml").read_text()


def write(tmp_path, text, name="bad.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def replace(pattern, new):
    out, n = re.subn(pattern, new, BASE, count=1, flags=re.M)
    assert n == 1, pattern
    return out


def expect_error(path, *fragments, overrides=(), kind=ScenarioError):
    with pytest.raises(kind) as info:
        load(path, overrides)
    message = str(info.value)
    assert "\n" not in message
    for fragment in fragments:
        assert fragment in message, message
    return message


def test_every_shipped_scenario_validates():
    assert len(scenario_files()) >= 5
    for name in scenario_files():
        assert load(name).name == name


def test_unknown_name_lists_valid_names():
    message = expect_error("no-such-scenario", "unknown scenario 'no-such-scenario'", "arm-pid", "arm-gain-sweep")
    assert "valid names" in message


def test_malformed_toml(tmp_path):
    expect_error(write(tmp_path, BASE + "\n[controller\n"), "bad.toml", "malformed TOML")


def test_unknown_top_level_key(tmp_path):
    expect_error(write(tmp_path, "colour = 'red'\n" + BASE), "bad.toml", "key 'colour'", "unknown key")


def test_unknown_nested_key(tmp_path):
    expect_error(write(tmp_path, replace(r"^kp = ", "kpp = [1.0, 1.0, 1.0]\nkp = ")), "key 'controller.kpp'",
                 "valid keys here")


def test_wrong_type(tmp_path):
    expect_error(write(tmp_path, replace(r"^duration_s = .*$", 'duration_s = "long"')), "key 'duration_s'",
                 "expected a number")


def test_wrong_vector_length(tmp_path):
    expect_error(write(tmp_path, replace(r"^kp = .*$", "kp = [1.0, 2.0]")), "key 'controller.kp'", "3 items")


@pytest.mark.parametrize(
    "pattern, new, key, expected",
    [
        (r"^duration_s = .*$", "duration_s = -1.0", "duration_s", "> 0"),
        (r"^control_dt_s = .*$", "control_dt_s = 0.0", "control_dt_s", "> 0"),
        (r"^kd = .*$", "kd = [750.0, -1.0, 750.0]", "controller.kd[1]", ">= 0"),
        (r"^duration_s = .*$", "duration_s = nan", "duration_s", "finite"),
        (r"^duration_s = .*$", "duration_s = inf", "duration_s", "finite"),
    ],
)
def test_out_of_range_numbers(tmp_path, pattern, new, key, expected):
    expect_error(write(tmp_path, replace(pattern, new)), "bad.toml", f"key '{key}'", expected)


def test_negative_mass(tmp_path):
    text = replace(r'^scene = .*$', 'scene = "arm3/scene.xml"\nbody_mass_kg = { ee = -30.0 }')
    expect_error(write(tmp_path, text), "key 'model.body_mass_kg.ee'", ">= 0.001 kg")


def test_unknown_body_in_mass_edit_lists_bodies(tmp_path):
    text = replace(r'^scene = .*$', 'scene = "arm3/scene.xml"\nbody_mass_kg = { hand = 30.0 }')
    with pytest.raises(ModelError, match="bad.toml: key 'model.body_mass_kg': no body named 'hand'; valid: .*ee"):
        load(write(tmp_path, text))


def test_control_period_not_a_multiple_of_the_timestep(tmp_path):
    with pytest.raises(ScenarioError, match=r"bad.toml: key 'control_dt_s': .*not a positive integer multiple"):
        load(write(tmp_path, replace(r"^control_dt_s = .*$", "control_dt_s = 0.003")))


def test_unreachable_target_names_target_and_radii(tmp_path):
    text = replace(r"^xyz_m = .*$", "xyz_m = [[2.0, 0.0, 1.0], [0.0, 0.0, 3.5]]")
    expect_error(write(tmp_path, text), "targets.xyz_m[1]", "[0, 0, 3.5]", "r_max = 2 m", kind=UnreachablePose)


def test_unknown_metric_in_success(tmp_path):
    expect_error(write(tmp_path, BASE + '\n[[success]]\nmetric = "speed"\nmax = 1.0\n'), "unknown metric 'speed'",
                 "max_target_error_m")


def test_criterion_without_bound(tmp_path):
    expect_error(write(tmp_path, BASE + '\n[[success]]\nmetric = "max_contacts"\n'), "needs min, max or equals")


def test_duration_shorter_than_the_schedule(tmp_path):
    expect_error(write(tmp_path, replace(r"^duration_s = .*$", "duration_s = 5.0")), "key 'duration_s'",
                 "at least 12 s")


def test_set_overrides_are_validated_like_the_file():
    sc = load("arm-pid", ["controller.kp=[1.0, 2.0, 3.0]", "success.0.max=0.2", "video.width=320"])
    assert sc.params.controller.kp == (1.0, 2.0, 3.0)
    assert sc.common.success[0].max == 0.2 and sc.params.video.width == 320
    expect_error("arm-pid", "key 'video.width'", "even", overrides=["video.width=321"])
    expect_error("arm-pid", "key 'controller.kp'", overrides=["controller.kp=fast"])
    expect_error("arm-pid", "key 'success.7'", "index below", overrides=["success.7.max=1"])


def test_every_error_is_bad_input_or_a_failed_run():
    """Two families by outcome: bad input exits 2, a run that failed exits 1; no error is in both or neither,
    wherever in the package it is defined."""
    import importlib
    import pkgutil

    import dezniro
    from dezniro.errors import InputError, RunFailure

    found = set()
    for info in pkgutil.walk_packages(dezniro.__path__, "dezniro."):
        module = importlib.import_module(info.name)
        found |= {c for c in vars(module).values() if isinstance(c, type) and issubclass(c, DezniroError)}
    found -= {DezniroError, InputError, RunFailure}
    assert {"ScenarioError", "UnreachablePose", "SimulationDiverged", "RunFault"} <= {c.__name__ for c in found}
    for cls in found:
        assert issubclass(cls, InputError) != issubclass(cls, RunFailure), cls
        assert cls.exit_code == (2 if issubclass(cls, InputError) else 1), cls


def test_simulating_task_needs_duration(tmp_path):
    expect_error(write(tmp_path, replace(r"^duration_s = .*$", "")), "key 'duration_s'", "missing")
