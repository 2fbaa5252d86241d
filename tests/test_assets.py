"""Every asset compiles, follows the MJCF conventions, and every model we build from the assets steps 1 s
under random control with no warning (Menagerie's model test) and follows the one collision scheme."""

import re
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from dezniro.paths import ASSETS_DIR
from dezniro.plan.grid import load_map
from dezniro.robots import denir
from dezniro.robots.actuators import ACTUATIONS
from dezniro.robots.collision import follows_scheme
from dezniro.scenes import arena, table
from dezniro.scenes.objects import BrickConfig, ObjectsConfig, SphereConfig, SpongeConfig, WallConfig

XML_FILES = sorted(ASSETS_DIR.rglob("*.xml"))
PARTS = [ASSETS_DIR / "arm3" / "part.xml", *sorted((ASSETS_DIR / "denir").glob("*.xml"))]
ALL_OBJECTS = ObjectsConfig(
    bricks=(BrickConfig("brick", (0.75, 0.5)),),
    walls=(WallConfig("wall", (0.9, -0.3, 0.775), rows=3, columns=4),),
    sponges=(SpongeConfig("sponge", (0.6, 0.1)),),
    spheres=(SphereConfig("ball", (0.45, 0.35, 1.15), appear_s=0.5),),
)


def built_models():
    """(label, spec) of every model the tasks build."""
    yield "arm3/scene.xml", mujoco.MjSpec.from_file(str(ASSETS_DIR / "arm3" / "scene.xml"))
    for arms in ACTUATIONS:
        yield f"table, {arms} arms, every object kind", table.build(denir.DenirConfig(arms=arms), ALL_OBJECTS).spec
    grid = load_map(ASSETS_DIR / "maps" / "denir_map.png", 0.0625, (-10.1, -10.1))
    yield "arena, wheeled base", arena.build(grid)[0].spec


BUILT = list(built_models())


@pytest.mark.parametrize("path", XML_FILES, ids=lambda p: str(p.relative_to(ASSETS_DIR)))
def test_compiler_radian_autolimits_and_compiles_alone(path):
    compilers = ET.parse(path).getroot().findall("compiler")
    assert compilers, f"{path} has no <compiler>"
    assert all(c.get("angle") == "radian" and c.get("autolimits") == "true" for c in compilers)
    mujoco.MjModel.from_xml_path(str(path))


def test_every_folder_has_a_readme():
    for folder in {p.parent for p in XML_FILES}:
        assert (folder / "README.md").is_file(), folder


@pytest.mark.parametrize("path", PARTS, ids=lambda p: str(p.relative_to(ASSETS_DIR)))
def test_masses_are_stated(path):
    """Every body of a part states its mass explicitly (an <inertial> element), never from geom density."""
    text = path.read_text()
    assert len(re.findall(r"<inertial\b", text)) == len(re.findall(r"<body\b", text))


@pytest.mark.parametrize("path", [ASSETS_DIR / "arm3" / "scene.xml", ASSETS_DIR / "denir" / "arm.xml",
                                  ASSETS_DIR / "denir" / "base.xml"], ids=lambda p: p.name)
def test_parts_with_joints_have_a_home_keyframe(path):
    model = mujoco.MjModel.from_xml_path(str(path))
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home") >= 0


@pytest.mark.parametrize("path", sorted((ASSETS_DIR / "scenes").glob("*.xml")), ids=lambda p: p.name)
def test_worlds_have_cameras_and_a_robot_frame(path):
    spec = mujoco.MjSpec.from_file(str(path))
    assert spec.frame("denir") is not None
    assert mujoco.MjModel.from_xml_path(str(path)).ncam >= 1


@pytest.mark.parametrize("label,spec", BUILT, ids=[b[0] for b in BUILT])
def test_built_model_steps_under_random_control_without_warnings(label, spec, random_control_check):
    model = spec.compile()
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    random_control_check(model, data)


@pytest.mark.parametrize("label,spec", BUILT, ids=[b[0] for b in BUILT])
def test_every_geom_follows_the_collision_scheme(label, spec):
    model = spec.compile()
    bad = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}" for g in range(model.ngeom)
           if not follows_scheme(int(model.geom_contype[g]), int(model.geom_conaffinity[g]))]
    assert not bad, f"{label}: geoms outside the scheme: {bad[:5]}"


def test_actuator_sets_have_bakers_limits():
    """Position servos within the joint range, velocity servos within Baxter's speeds, torque motors at its peak
    torques (50 N·m S0-E1, 15 N·m W0-W2); gravity compensated by MuJoCo except for the torque set."""
    for arms in ACTUATIONS:
        model = table.build(denir.DenirConfig(arms=arms), ObjectsConfig()).spec.compile()
        for side in denir.ARMS:
            for j in denir.ARM_JOINTS:
                a = model.actuator(f"{side}/{j}")
                peak = 50.0 if j[0] in "se" else 15.0
                np.testing.assert_allclose(a.forcerange, [-peak, peak])
                joint = model.joint(f"{side}/{j}")
                if arms == "position":
                    np.testing.assert_allclose(a.ctrlrange, joint.range)
                elif arms == "velocity":
                    np.testing.assert_allclose(a.ctrlrange, [-2.0, 2.0] if j[0] in "se" else [-4.0, 4.0])
                else:
                    np.testing.assert_allclose(a.ctrlrange, [-peak, peak])
                assert bool(model.jnt_actgravcomp[joint.id]) == (arms != "torque")
            assert (model.body_gravcomp[model.body(f"{side}/s0").id] == 1.0) == (arms != "torque")
