"""Every asset compiles, follows the MJCF conventions, and every model we build from the assets steps 1 s
under random control with no warning (Menagerie's model test) and follows the one collision scheme."""

import re
import xml.etree.ElementTree as ET
from pathlib import Path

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
PARTS = [ASSETS_DIR / "arm3" / "part.xml",
         *(p for p in sorted((ASSETS_DIR / "denir").glob("*.xml")) if not p.name.startswith("scene"))]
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


def _make_denir_mjcf():
    import importlib.util

    REPO_ROOT = Path(__file__).resolve().parent.parent

    spec = importlib.util.spec_from_file_location("make_denir_mjcf", REPO_ROOT / "scripts" / "make_denir_mjcf.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_denir_mjcf_files_are_what_the_build_writes_today():
    """assets/denir/denir_*.xml and scene_table.xml are generated from the MjSpec build: committed files that
    differ from what scripts/make_denir_mjcf.py writes now are stale (run it)."""
    make = _make_denir_mjcf()
    for path, text in make.outputs().items():
        assert path.read_text(encoding="utf-8") == text, f"{path.name} is stale: run scripts/make_denir_mjcf.py"


def _model_facts(model):
    """What two builds of one robot must share: bodies (name, parent, mass, inertia, pose, gravity
    compensation), joints (name, type, body, range, damping, armature), actuators (name, joint, gains, biases,
    ranges), geoms (name, type, body, collision bits, group, size, friction). Names, kinds and bits are text
    (compared exactly), the rest numbers."""
    def name(kind, i):
        return mujoco.mj_id2name(model, kind, int(i))

    body, joint = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT
    bodies = {name(body, b): (name(body, model.body_parentid[b]), model.body_mass[b], *model.body_inertia[b],
                              *model.body_pos[b], *model.body_quat[b], model.body_gravcomp[b])
              for b in range(model.nbody)}
    joints = {name(joint, j): (f"type {model.jnt_type[j]}", name(body, model.jnt_bodyid[j]),
                               f"actuator gravcomp {model.jnt_actgravcomp[j]}", *model.jnt_range[j],
                               model.dof_damping[model.jnt_dofadr[j]], model.dof_armature[model.jnt_dofadr[j]])
              for j in range(model.njnt)}
    actuators = {name(mujoco.mjtObj.mjOBJ_ACTUATOR, a): (
        name(joint, model.actuator_trnid[a, 0]),
        f"limited {model.actuator_ctrllimited[a]} {model.actuator_forcelimited[a]}",
        *model.actuator_gainprm[a, :3], *model.actuator_biasprm[a, :3], *model.actuator_ctrlrange[a],
        *model.actuator_forcerange[a]) for a in range(model.nu)}
    geoms = {name(mujoco.mjtObj.mjOBJ_GEOM, g) or f"{name(body, model.geom_bodyid[g])}#{g}": (
        f"type {model.geom_type[g]}", name(body, model.geom_bodyid[g]),
        f"bits {model.geom_contype[g]} {model.geom_conaffinity[g]} group {model.geom_group[g]}",
        *model.geom_size[g], *model.geom_friction[g]) for g in range(model.ngeom)}
    return {"bodies": bodies, "joints": joints, "actuators": actuators, "geoms": geoms}


def _assert_same_model(from_file, built):
    """The same facts; the numbers to MuJoCo's XML writer's 6 significant digits (the file's rounding)."""
    a, b = _model_facts(from_file), _model_facts(built)
    for part in a:
        assert a[part].keys() == b[part].keys(), part
        for key, fa in a[part].items():
            fb = b[part][key]
            assert [x for x in fa if isinstance(x, str)] == [x for x in fb if isinstance(x, str)], (part, key)
            na = np.array([x for x in fa if not isinstance(x, str)], dtype=float)
            nb = np.array([x for x in fb if not isinstance(x, str)], dtype=float)
            assert np.allclose(na, nb, rtol=1e-5, atol=1e-6), (part, key, na, nb)


@pytest.mark.parametrize("arms", ACTUATIONS)
def test_denir_mjcf_file_loads_alone_and_is_the_mjspec_build(arms):
    """Each robot file loads with MjModel.from_xml_path and is the robot the tasks build: the same bodies,
    joints, actuators, masses and collision bits; its home keyframe holds still."""
    from_file = mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "denir" / f"denir_{arms}.xml"))
    spec = mujoco.MjSpec()
    spec.worldbody.add_frame(name="denir")
    denir.attach(spec, "denir", denir.DenirConfig(arms=arms))
    _assert_same_model(from_file, spec.compile())
    data = mujoco.MjData(from_file)
    mujoco.mj_resetDataKeyframe(from_file, data, from_file.key("home").id)
    home = data.qpos.copy()
    for _ in range(250):  # 0.5 s
        mujoco.mj_step(from_file, data)
    drift = np.abs(data.qpos - home).max()
    assert drift < (1e-3 if arms != "torque" else np.inf), drift  # torque motors at 0 hold nothing: no claim


def test_denir_table_scene_is_the_table_world_the_tasks_build():
    """scene_table.xml (the table scene with denir_position.xml included) compiles to the world the
    position-control tasks build with no objects."""
    from_file = mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "denir" / "scene_table.xml"))
    _assert_same_model(from_file, table.build(denir.DenirConfig(arms="position"), ObjectsConfig()).spec.compile())
    assert from_file.ncam >= 1
