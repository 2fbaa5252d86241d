"""Every asset compiles, follows the MJCF conventions and steps 1 s under random control with no warning."""

import re
import xml.etree.ElementTree as ET

import mujoco
import pytest

from dezniro.paths import ASSETS_DIR

XML_FILES = sorted(ASSETS_DIR.rglob("*.xml"))
SCENES = sorted(ASSETS_DIR.rglob("scene.xml"))


def test_assets_exist():
    assert SCENES, "no scene.xml under assets/"


@pytest.mark.parametrize("path", XML_FILES, ids=lambda p: str(p.relative_to(ASSETS_DIR)))
def test_compiler_radian_autolimits(path):
    compilers = ET.parse(path).getroot().findall("compiler")
    assert compilers, f"{path} has no <compiler>"
    assert all(c.get("angle") == "radian" and c.get("autolimits") == "true" for c in compilers)


@pytest.mark.parametrize("path", SCENES, ids=lambda p: str(p.parent.relative_to(ASSETS_DIR)))
def test_part_layout(path):
    folder = path.parent
    assert (folder / "part.xml").is_file()
    assert (folder / "README.md").is_file()
    model = mujoco.MjModel.from_xml_path(str(path))
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home") >= 0
    assert model.ncam >= 1


@pytest.mark.parametrize("path", SCENES, ids=lambda p: str(p.parent.relative_to(ASSETS_DIR)))
def test_steps_under_random_control_without_warnings(path, random_control_check):
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    random_control_check(model, data)


@pytest.mark.parametrize("path", SCENES, ids=lambda p: str(p.parent.relative_to(ASSETS_DIR)))
def test_masses_are_stated(path):
    """Every body with geoms states its mass explicitly (an <inertial> element), never from geom density."""
    text = (path.parent / "part.xml").read_text()
    bodies = re.findall(r"<body\b", text)
    inertials = re.findall(r"<inertial\b", text)
    assert len(inertials) == len(bodies)
