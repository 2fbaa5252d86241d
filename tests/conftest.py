"""Shared fixtures. Importing dezniro first picks MuJoCo's off-screen GL backend before mujoco loads."""

import dezniro  # noqa: F401  (sets MUJOCO_GL)
import mujoco
import pytest

from dezniro.paths import ASSETS_DIR


@pytest.fixture(scope="session")
def arm_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "arm3" / "scene.xml"))
