"""The labs as exercises (examples/): each stub says in one line what to fill in; filled with the package's
own reference functions, each exercise's scenarios pass; the exercise files are the shipped scenarios with a
controller, nothing else changed."""

import shutil
import tomllib
from pathlib import Path

import pytest

from dezniro import cli
from dezniro.paths import SCENARIOS_DIR

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

# Each exercise file, its stubs, and the package's reference for each (what "filled in" means).
REFERENCES = {
    "model/pid.py": {"pid_torque": "dezniro.control.pid"},
    "interact/velocity.py": {"twist": "dezniro.kinematics.twist", "damped_pinv": "dezniro.kinematics.twist:dpinv",
                             "null_space": "dezniro.kinematics.twist:nullspace",
                             "posture_velocity": "dezniro.control.velocity"},
    "interact/torque.py": {"joint_torque": "dezniro.control.force"},
}
# Each exercise scenario and the stub its run meets first.
SCENARIOS = {
    "model/arm-pid.toml": "pid_torque",
    "model/arm-gain-sweep.toml": "pid_torque",
    "interact/velocity-circle.toml": "twist",
    "interact/velocity-pick.toml": "twist",
    "interact/velocity-posture.toml": "twist",
    "interact/table-wipe.toml": "joint_torque",
}


def filled(tmp_path: Path) -> Path:
    """A copy of examples/ whose stubs are the package's references (imported over them, at the end of each
    exercise file)."""
    out = tmp_path / "examples"
    shutil.copytree(EXAMPLES, out)
    for name, stubs in REFERENCES.items():
        lines = []
        for stub, ref in stubs.items():
            module, _, attr = ref.partition(":")
            lines.append(f"from {module} import {attr or stub} as {stub}  # the reference, filled in\n")
        with (out / name).open("a") as f:
            f.write("\n" + "".join(lines))
    return out


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_each_exercise_stub_fails_with_one_clear_line(tmp_path, capsys, scenario):
    assert cli.main([str(EXAMPLES / scenario), "--no-video", "--out", str(tmp_path / "o")]) == 1
    out, err = capsys.readouterr()
    verdict = [line for line in out.splitlines() if "FAILED" in line]
    assert len(verdict) == 1 and f"is not filled in yet: fill in {SCENARIOS[scenario]} in examples/" in verdict[0], out
    assert err == "", "no traceback for a stub"


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_filled_with_the_references_each_exercise_passes(tmp_path, capsys, scenario):
    examples = filled(tmp_path)
    assert cli.main([str(examples / scenario), "--no-video", "--out", str(tmp_path / "o")]) == 0, capsys.readouterr()


def test_the_exercise_files_are_the_shipped_scenarios_with_a_controller():
    """Nothing but ``[controllers]`` differs from the shipped file of the same name (and, for a torque
    controller of the student's, the law it needs: the seven motors of ``force.law = "python"``, deciding every
    physics step), so passing means the scenario's own criteria."""
    for scenario in SCENARIOS:
        ours = tomllib.loads((EXAMPLES / scenario).read_text())
        shipped = tomllib.loads((SCENARIOS_DIR / Path(scenario).name).read_text())
        controllers = ours.pop("controllers")
        if ours.get("task") == "torque":
            assert ours["force"].pop("law") == "python" and ours.pop("control_dt_s") == 0.002
            shipped.pop("control_dt_s")
        assert ours == shipped, scenario
        assert all((EXAMPLES / scenario).parent.joinpath(v.split(":")[0]).is_file() for v in controllers.values())


def test_every_stub_raises_and_names_itself():
    """Each stub in the exercise files is listed above with its reference, and raises NotImplementedError
    naming itself (so the one line says what to fill in)."""
    import ast

    for name, stubs in REFERENCES.items():
        tree = ast.parse((EXAMPLES / name).read_text())
        raising = {f.name for f in tree.body if isinstance(f, ast.FunctionDef)
                   and any(isinstance(n, ast.Raise) and "NotImplementedError" in ast.unparse(n) and f.name in ast.unparse(n)
                           for n in ast.walk(f))}
        assert raising == set(stubs), name
