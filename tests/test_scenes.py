"""Worlds from the scenario's data: objects with stated masses, a wall in running bond that stands still, a
sponge softer than a brick, an obstacle that appears at its time; DE NIRO composed from its parts."""

import math

import mujoco
import numpy as np
import pytest

from dezniro.control.groups import GroupedController
from dezniro.robots import denir
from dezniro.scenes import table
from dezniro.scenes.objects import (
    PARKED_Z_M,
    BrickConfig,
    ObjectsConfig,
    SphereConfig,
    SpongeConfig,
    WallConfig,
    box_inertia,
    wall_bricks,
)
from dezniro.sim import loop
from dezniro.sim.episode import Episode
from dezniro.sim.observers import TrajectoryLogger
from dezniro.tasks import load
from dezniro.tasks.drive import REST_SINK_M, DriveTask


def world_episode(objects, duration_s, observers=()):
    world = table.build(denir.DenirConfig(), objects)
    model = world.spec.compile()
    q_home = denir.arm_qpos(model, model.qpos0)

    def start(model, data, seed):
        data.qpos[:] = q_home

    ep = Episode(model, mujoco.MjData(model), duration_s, 0.01, start, observers, world.changes, world.groups)
    return ep, GroupedController(world.groups, {})


def test_running_bond():
    w = WallConfig("wall", (1.0, 0.0, 0.0), rows=4, columns=5, brick_size_m=(0.2, 0.1, 0.05), gap_m=0.0)
    bricks = wall_bricks(w)
    per_row = [sum(1 for n, _, _ in bricks if n.startswith(f"wall/r{r}c")) for r in range(4)]
    assert per_row == [5, 6, 5, 6], "odd courses: four full bricks and a half brick at each end"
    for r in range(4):
        row = [(c, s) for n, c, s in bricks if n.startswith(f"wall/r{r}c")]
        lo = min(c[0] - s[0] / 2 for c, s in row)
        hi = max(c[0] + s[0] / 2 for c, s in row)
        assert (lo, hi) == pytest.approx((0.5, 1.5)), "every course ends flush with the others"
        assert all(c[2] == pytest.approx((r + 0.5) * 0.05) for c, _ in row)
    def joints(r):
        return sorted(round(c[0] + s[0] / 2, 9) for n, c, s in bricks if n.startswith(f"wall/r{r}c"))[:-1]

    assert all(min(abs(j - k) for k in joints(1)) == pytest.approx(0.1) for j in joints(0)), \
        "the joints of one course sit at the middle of the bricks of the next"
    gapped = wall_bricks(WallConfig("wall", (1.0, 0.0, 0.0), rows=2, columns=5, brick_size_m=(0.2, 0.1, 0.05),
                                    gap_m=0.002))
    assert [round(s[0], 9) for _, _, s in gapped[:6]] == [0.198] * 5 + [0.098]


def test_objects_have_their_stated_mass_and_inertia_at_their_centre():
    objects = ObjectsConfig(bricks=(BrickConfig("brick", (0.75, 0.5), mass_kg=0.7, size_m=(0.1, 0.05, 0.2)),),
                            sponges=(SpongeConfig("sponge", (0.6, 0.0)),))
    model = table.build(denir.DenirConfig(), objects).spec.compile()
    for name, mass, size in (("brick", 0.7, (0.1, 0.05, 0.2)), ("sponge", 0.05, (0.10, 0.07, 0.04))):
        b = model.body(name)
        assert model.body_mass[b.id] == pytest.approx(mass)
        np.testing.assert_allclose(sorted(model.body_inertia[b.id]), sorted(box_inertia(mass, size)), rtol=1e-12)
        np.testing.assert_allclose(model.body_ipos[b.id], 0.0, atol=1e-15)


def test_a_wall_on_the_table_stands_still_for_two_seconds():
    """The bricks settle into MuJoCo's soft contacts (about 0.25 mm per course, straight down, in the first
    0.2 s; the stack then bobs by about 0.15 mm in them): nothing slides sideways, nothing tilts, and after
    settling nothing moves by more than one course's contact give."""
    wall = WallConfig("wall", (0.9, -0.3, 0.775), rows=4, columns=5, yaw_deg=90.0)
    names = [n for n, _, _ in wall_bricks(wall)]
    logger = TrajectoryLogger(bodies=names)
    ep, controller = world_episode(ObjectsConfig(walls=(wall,)), 2.0, [logger])
    loop.run(ep, controller)
    arrays = logger.arrays()
    settled = int(np.searchsorted(arrays["time"], 0.2))
    for n in names:
        p = arrays[f"pos/{n}"]
        assert np.abs(p[:, :2] - p[0, :2]).max() < 1e-4, (n, "slid")
        assert np.abs(p[settled:] - p[settled]).max() < 0.25e-3, (n, "moved after settling")
        assert 0.0 <= p[0, 2] - p[-1, 2] < 4 * 0.4e-3, (n, "sank more than four courses of contact give")
        q0, q = arrays[f"quat/{n}"][0], arrays[f"quat/{n}"]
        tilt = 2 * np.arccos(np.clip(np.abs(q @ q0), 0.0, 1.0))
        assert np.degrees(tilt).max() < 0.1, (n, "tilted")
    assert len(names) == 22


def test_the_sponge_gives_way_more_than_a_brick():
    """Resting under its own weight, the compliant sponge sinks deeper into the table than a rigid box of the
    same mass and footprint."""
    same = dict(mass_kg=0.05)
    objects = ObjectsConfig(bricks=(BrickConfig("box", (0.75, 0.3), size_m=(0.10, 0.07, 0.04), **same),),
                            sponges=(SpongeConfig("sponge", (0.75, -0.3), **same),))
    ep, controller = world_episode(objects, 1.0)
    loop.run(ep, controller)
    d = ep.data
    sink = {n: 0.775 + 0.02 - d.body(n).xpos[2] for n in ("box", "sponge")}
    assert sink["sponge"] > 3 * sink["box"] and sink["sponge"] < 0.01, sink


def test_a_sphere_appears_at_its_time():
    sphere = SphereConfig("ball", (0.45, 0.35, 1.15), radius_m=0.05, appear_s=0.5)
    logger = TrajectoryLogger(bodies=("ball",))
    ep, controller = world_episode(ObjectsConfig(spheres=(sphere,)), 1.0, [logger])
    loop.run(ep, controller)
    arrays = logger.arrays()
    t, z = arrays["time"], arrays["pos/ball"][:, 2]
    assert np.all(z[t < 0.5 - 1e-9] == pytest.approx(1.15 + PARKED_Z_M))
    assert np.all(z[t >= 0.5 - 1e-9] == pytest.approx(1.15))
    assert ep.model.body_mocapid[ep.model.body("ball").id] >= 0, "an obstacle, moved by the episode only"


def test_denir_is_one_robot_of_parts():
    """Base -> torso -> two arms: every arm body descends from the base; the mounts are Baxter's."""
    model = table.build(denir.DenirConfig(), ObjectsConfig()).spec.compile()
    base = model.body("base/chassis").id
    for side in denir.ARMS:
        b = model.body(f"{side}/w2").id
        chain = []
        while b:
            chain.append(model.body(b).name)
            b = model.body_parentid[b]
        assert chain[-3:] == [f"{side}/s0", "torso/body", "base/chassis"]
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(data.xpos[model.body(f"{side}/s0").id],
                                   [0.064027, 0.259027 * (1 if side == "left" else -1), 0.93 + 0.129626], atol=1e-12)
    assert model.body_rootid[model.body("left/s0").id] == base


def test_rigid_arms_are_the_jointed_arms_fixed_in_the_tuck():
    """``arms = "rigid"`` removes the arms' joints: every geom and body sits where the jointed arms put them
    at Baxter's tuck (grippers open), with the same masses (independent: MuJoCo's forward kinematics of the
    jointed model)."""
    def built(arms):
        spec = mujoco.MjSpec()
        spec.worldbody.add_frame(name="denir")
        denir.attach(spec, "denir", denir.DenirConfig(arms=arms, base="fixed"))
        return spec.compile()

    jointed, rigid = built("position"), built("rigid")
    assert rigid.njnt == 0 and rigid.nu == 0 and jointed.njnt == 18
    d_jointed, d_rigid = mujoco.MjData(jointed), mujoco.MjData(rigid)
    d_jointed.qpos[:] = denir.arm_qpos(jointed, jointed.qpos0, "tucked")
    mujoco.mj_kinematics(jointed, d_jointed)
    mujoco.mj_kinematics(rigid, d_rigid)
    assert jointed.ngeom == rigid.ngeom and jointed.nbody == rigid.nbody
    np.testing.assert_allclose(d_rigid.geom_xpos, d_jointed.geom_xpos, atol=1e-12)
    np.testing.assert_allclose(d_rigid.geom_xmat, d_jointed.geom_xmat, atol=1e-12)
    np.testing.assert_allclose(d_rigid.xipos, d_jointed.xipos, atol=1e-12)
    np.testing.assert_array_equal(rigid.body_mass, jointed.body_mass)
    assert not rigid.body_gravcomp.any(), "a rigid arm has no joint to carry a compensation through"


def test_a_driving_robot_stands_on_the_floor_with_all_its_weight():
    """MuJoCo's gravity compensation is a force on the body: under the base's free joint it would lift the
    whole robot (it took the arms' 40 kg off the floor). In the arena nothing is compensated, and the floor's
    normal forces at rest carry the robot's whole weight (independent: its mass times g)."""
    sc = load("drive-prm")
    setup = DriveTask().build(sc)
    setup.episode.reset(0)
    m, d = setup.episode.model, setup.episode.data
    assert not m.body_gravcomp.any()
    mujoco.mj_step(m, d, 400)  # 2 s at rest, wheels commanded still
    force = np.zeros(6)
    normal = 0.0
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, force)
        normal += force[0]
    weight = float(m.body_subtreemass[m.body("base/chassis").id]) * -m.opt.gravity[2]
    assert weight == pytest.approx(104.239 * 9.81, rel=1e-3)
    assert normal == pytest.approx(weight, rel=1e-3)
    assert float(d.qpos[2]) == pytest.approx(-REST_SINK_M, abs=2e-6), "REST_SINK_M is the depth it settles to"


def test_the_tucked_robot_fits_the_disc_the_planner_dilates_for():
    """drive-prm plans for a 1.0 m disc: with the arms tucked, no collision geom of DE NIRO reaches beyond
    the chassis' 0.5 m radius (checked on each geom's exact shape)."""
    sc = load("drive-prm")
    setup = DriveTask().build(sc)
    setup.episode.reset(0)
    m, d = setup.episode.model, setup.episode.data
    centre = d.site("base/center").xpos[:2]
    root = m.body("base/chassis").id
    worst = 0.0
    for g in range(m.ngeom):
        if not m.geom_contype[g] or m.body_rootid[m.geom_bodyid[g]] != root:
            continue
        size, rot, pos = m.geom_size[g], d.geom_xmat[g].reshape(3, 3), d.geom_xpos[g]
        kind = m.geom_type[g]
        if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            points, pad = [pos], size[0]
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            points, pad = [pos + rot[:, 2] * size[1], pos - rot[:, 2] * size[1]], size[0]
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            angles = np.linspace(0, 2 * math.pi, 360, endpoint=False)
            points = [pos + s * rot[:, 2] * size[1] + size[0] * (math.cos(a) * rot[:, 0] + math.sin(a) * rot[:, 1])
                      for s in (1, -1) for a in angles]
            pad = 0.0
        else:
            corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3)
            points, pad = [pos + rot @ (c * size) for c in corners], 0.0
        worst = max(worst, max(float(np.linalg.norm(p[:2] - centre)) for p in points) + pad)
    assert worst <= 0.5 + 1e-9, worst
    assert sc.params.robot.width_m == 1.0
