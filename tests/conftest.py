"""Shared fixtures. Importing dezniro first picks MuJoCo's off-screen GL backend before mujoco loads."""

# isort: skip_file  (dezniro must be imported before mujoco: it chooses MuJoCo's GL backend)
import json
from collections.abc import Callable
from pathlib import Path

import dezniro  # noqa: F401  (sets MUJOCO_GL: first, before anything imports mujoco)
import mujoco
import numpy as np
import pytest

from dezniro.paths import ASSETS_DIR


@pytest.fixture(scope="session")
def arm_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "arm3" / "scene.xml"))


def step_randomly_without_warnings(model: mujoco.MjModel, data: mujoco.MjData, seconds: float = 1.0) -> None:
    """Step under uniform random controls within ctrlrange; no MuJoCo warning, finite state (Menagerie's test)."""
    rng = np.random.default_rng(0)
    lo, hi = model.actuator_ctrlrange.T
    for _ in range(int(seconds / model.opt.timestep)):
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
    n = int(mujoco.mjtWarning.mjNWARNING)
    assert [data.warning[i].number for i in range(n)] == [0] * n
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()


@pytest.fixture
def random_control_check() -> Callable[..., None]:
    return step_randomly_without_warnings


@pytest.fixture
def run_twice(tmp_path: Path) -> Callable[[str], tuple[Path, Path]]:
    """Run a scenario headless into two fresh folders; returns them."""
    from dezniro import runner
    from dezniro.tasks import load

    def go(name: str) -> tuple[Path, Path]:
        outs = (tmp_path / "a", tmp_path / "b")
        for out in outs:
            out.mkdir()
            runner.execute(load(name), out, video=False)
        return outs

    return go


def deterministic_metrics(out: Path) -> dict:
    """metrics.json without the wall-clock keys (``*_wall_s``)."""
    return {k: v for k, v in json.loads((out / "metrics.json").read_text()).items() if not k.endswith("_wall_s")}
