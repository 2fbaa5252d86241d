"""The interaction lab's torque control (tasks H–I, ``task = "torque"``): one arm through its torque motors,
the other holding.

The arm plays the file's ``[[steps]]`` (the pick, a pull-back) as position control built on the motors,
then the ``[force]`` phases: the lab's τ = Jᵀ F with its Cartesian PD (``dezniro.control.force``). What
the scene holds decides what is measured: with ``[throw]`` the thrown brick and the wall (bricks knocked,
release speed, where the brick first touched the wall), with ``[wipe]`` the sponge (the table area its
contact patch swept, the normal force, contact time, tilt) and a coverage map. Every torque run counts the
motors' saturated ticks and the arm–arm, arm–table and arm–wall contacts. All of it from the logged state.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro import plots
from dezniro.control.force import ForceGains, ForcePhase, ForceStage, Law, NativeTorqueArm, TorqueArm, TorqueGripper
from dezniro.control.plugin import GripperReference, Handout, JointReference
from dezniro.control.sequence import FINGER_OPEN_M, ArmSequence, StepConfig, plan_sequence
from dezniro.errors import ModelError, ScenarioError
from dezniro.metrics.record import MetricsRecord, family
from dezniro.names import compile_spec, subtree_geoms
from dezniro.robots.actuators import PEAK_TORQUE_NM, TorqueLawModel, add_torque_law
from dezniro.robots.denir import ARM_JOINTS, DenirConfig, arm_qpos, joint_dof_indices, joint_qpos_indices
from dezniro.scenario import Scenario
from dezniro.scenes import table
from dezniro.scenes.objects import (
    TABLE_TOP_Z_M,
    BrickConfig,
    FreeStarts,
    ObjectsConfig,
    SpongeConfig,
    WallConfig,
    wall_bricks,
)
from dezniro.sim.episode import Episode
from dezniro.sim.loop import Controller
from dezniro.sim.observers import TrajectoryLogger
from dezniro.tasks.base import (
    Arrays,
    Built,
    Measured,
    Outcome,
    RowRun,
    SimulatedTask,
    SimulationParams,
    compile_checked,
)

Side = Literal["left", "right"]
GRIPPER_OPENING_M = 2 * FINGER_OPEN_M  # the pads' widest gap [m]
TABLE_HALF_M = (0.4, 0.8)  # the table top's half sizes (assets/scenes/table.xml), about its centre
TABLE_CENTRE_XY_M = (0.75, 0.0)
TABLE_TIMESTEP_S = 0.002  # assets/scenes/table.xml's <option timestep>
WALL_SETTLE_S = 0.5  # a dry-stacked wall sinks ~2 mm into its soft contacts in the first 0.1 s, then stands


@dataclass(frozen=True)
class ForceConfig:
    """The arm that moves, its force phases (repeated ``cycles`` times), the force law's gains, whether its
    torques compensate gravity, and who computes the law (``law``: ``mujoco``, MuJoCo's actuators every physics
    step; ``python``, ``dezniro.control.force.TorqueArm`` every control tick, through the seven motors, as a
    controller of the user's does). The lab: ``[physics] gravity_m_s2 = 0.01`` and no compensation (τ_g
    dropped); beyond the lab: full gravity with MuJoCo's bias forces b(q, q̇) added to every torque."""

    phases: tuple[ForcePhase, ...] = field(metadata={"min_len": 1})
    compensate: bool = True
    arm: Side = "left"
    cycles: int = field(default=1, metadata={"min": 1, "max": 100})
    gains: ForceGains = ForceGains()
    follow_s: float = field(default=0.1, metadata={"min": 0.0, "max": 2.0, "unit": "s"})  # after a release
    law: Law = "mujoco"


@dataclass(frozen=True)
class ThrowConfig:
    """What the throw metrics watch: the thrown brick and the wall."""

    object: str = "brick"
    wall: str = "wall"


@dataclass(frozen=True)
class WipeConfig:
    """What the wipe metrics watch: the sponge, the table region to wipe (x_min, x_max, y_min, y_max) [m]
    and the coverage grid's cell size."""

    region_m: tuple[float, float, float, float] = field(metadata={"min": -2.0, "max": 2.0, "unit": "m"})
    object: str = "sponge"
    cell_m: float = field(default=0.01, metadata={"min": 0.002, "max": 0.1, "unit": "m"})

    def check(self) -> tuple[str, str] | None:
        """A region with positive area."""
        x0, x1, y0, y1 = self.region_m
        if not (x1 > x0 and y1 > y0):
            return "region_m", f"expected x_min < x_max and y_min < y_max, got {list(self.region_m)}"
        return None


@dataclass(frozen=True, kw_only=True)
class TorqueParams(SimulationParams):
    """The torque task's keys: the steps before the force stage, the force stage, the objects, and what to
    measure (``[throw]`` and/or ``[wipe]``)."""

    steps: tuple[StepConfig, ...] = field(metadata={"min_len": 1})
    force: ForceConfig
    bricks: tuple[BrickConfig, ...] = ()
    walls: tuple[WallConfig, ...] = ()
    sponges: tuple[SpongeConfig, ...] = ()
    throw: ThrowConfig | None = None
    wipe: WipeConfig | None = None
    force_delay_s: float = field(default=0.2, metadata={"min": 0.0, "max": 10.0, "unit": "s"})

    def objects(self) -> ObjectsConfig:
        return ObjectsConfig(bricks=self.bricks, walls=self.walls, sponges=self.sponges)


def build_world(scenario: Scenario[TorqueParams],
                reference_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
                ) -> tuple[table.World, mujoco.MjModel]:
    """The table with DE NIRO (the force arm on its torque motors, with the law's actuators when MuJoCo runs
    it, holding ``reference_quat``; the other arm on its position servos) and the objects, compiled with the
    file's ``[physics]`` (a resting wall sleeps until the brick comes)."""
    p = scenario.params
    world = table.build(DenirConfig.one_arm(p.force.arm, "torque"), p.objects())
    if p.force.law == "mujoco":
        g = p.force.gains
        law = TorqueLawModel(kp=(*g.kp_n_m, *g.kp_rot_nm_rad), kd=(*g.kd_n_s_m, *g.kd_rot_nm_s_rad),
                             joint_kd=g.joint_kd, reference_quat=reference_quat, compensate=p.force.compensate)
        world.groups[f"{p.force.arm}_arm"] += add_torque_law(world.spec, p.force.arm, law)
    return world, compile_checked(world.spec, scenario, p.control_dt_s)


def commanded_orientation(robot: mujoco.MjModel, side: str,
                          q_arm: NDArray[np.float64]) -> tuple[float, float, float, float]:
    """The hand's orientation (w, x, y, z) at the arm's joint angles ``q_arm`` [rad], by forward kinematics."""
    data = mujoco.MjData(robot)
    data.qpos[:] = arm_qpos(robot, robot.qpos0)
    data.qpos[joint_qpos_indices(robot, side)] = q_arm
    mujoco.mj_kinematics(robot, data)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, data.site(f"{side}/tcp").xmat)
    w, x, y, z = quat.tolist()
    return w, x, y, z


def ik_model() -> mujoco.MjModel:
    """DE NIRO at the table without the objects: what the IK needs (it avoids the table and the other arm;
    free objects are not in its collision model). A wall's bricks would add 6 degrees of freedom each to
    every QP mink solves (33 bricks: 1.1 s of IK instead of 0.1 s); the arms' joints are the same."""
    return compile_spec(table.build(DenirConfig(arms="torque"), ObjectsConfig()).spec)


def _check_wall(src: Path, i: int, w: WallConfig) -> None:
    """A wall stands wholly on the table top or wholly beside the table on the floor."""
    key = f"walls[{i}]"
    on_table = abs(w.origin_m[2] - TABLE_TOP_Z_M) < 1e-6
    on_floor = abs(w.origin_m[2]) < 1e-6
    if not (on_table or on_floor):
        raise ScenarioError(f"{src}: key '{key}.origin_m': a wall stands on the table (z = {TABLE_TOP_Z_M} m) or "
                            f"the floor (z = 0), got z = {w.origin_m[2]:g}")
    (cx, cy), (hx, hy) = TABLE_CENTRE_XY_M, TABLE_HALF_M
    for name, centre, size in wall_bricks(w):
        yaw = math.radians(w.yaw_deg)
        ex = abs(math.cos(yaw)) * size[0] / 2 + abs(math.sin(yaw)) * size[1] / 2  # the brick's footprint
        ey = abs(math.sin(yaw)) * size[0] / 2 + abs(math.cos(yaw)) * size[1] / 2
        inside = abs(centre[0] - cx) + ex <= hx and abs(centre[1] - cy) + ey <= hy
        clear = abs(centre[0] - cx) - ex >= hx or abs(centre[1] - cy) - ey >= hy
        if on_table and not inside:
            raise ScenarioError(f"{src}: key '{key}.origin_m': brick {name} at ({centre[0]:.3f}, {centre[1]:.3f}) m "
                                f"overhangs the table top (x {cx - hx:g}..{cx + hx:g}, y {cy - hy:g}..{cy + hy:g} m)")
        if on_floor and not clear:
            raise ScenarioError(f"{src}: key '{key}.origin_m': brick {name} at ({centre[0]:.3f}, {centre[1]:.3f}) m "
                                "stands under the table; a wall on the floor must be clear of it")


@dataclass(frozen=True)
class ThrowMetrics(MetricsRecord):
    """The throw: the wall's bricks and how many it lost, the release, where the brick first touched the wall
    (along its length and above its base [m]), the arm's contacts with it, and whether the wall stood still
    until the brick came."""

    wall_bricks: int
    bricks_knocked: int
    knocked_fraction: float
    arm_wall_contacts: int
    wall_hit: bool
    released: bool
    release_speed_m_s: float | None
    release_y_m: float | None
    first_touch_along_m: float | None
    first_touch_height_m: float | None
    wall_settle_m: float
    wall_moved_before_hit_m: float
    thrown_on_table: bool


@dataclass(frozen=True)
class WipeMetrics(MetricsRecord):
    """The wipe: the region's share the sponge's contact patch swept, its normal force while pressed [N], the
    share of the strokes in contact, its largest tilt, whether the hand still holds it, the strokes' time."""

    coverage_fraction: float
    normal_force_mean_N: float | None
    normal_force_min_N: float | None
    normal_force_max_N: float | None
    contact_fraction: float
    sponge_tilt_max_deg: float
    sponge_held_at_end: bool
    wipe_s: float


@dataclass(frozen=True)
class TorqueMetrics(MetricsRecord):
    """The torque task's metrics: every run's, and the throw's or the wipe's."""

    arm_arm_contacts: int
    arm_table_contacts: int
    saturated_ticks: int
    saturated_fraction: float
    force_stage_s: float
    force_stage_end_s: float
    phases_run: int
    phases_timed_out: int  # phases that ran out their max_s before the hand passed their stop
    other_arm_drift_m: float
    duration_s: float
    unreachable: bool = False
    peak_torque_Nm: Mapping[str, float] = family("peak_torque_{}_Nm")
    throw: ThrowMetrics | None = None
    wipe: WipeMetrics | None = None


@dataclass(frozen=True)
class TorqueState:
    """What the measurement needs of the build: when the force stage starts [s], the force arm's joint dofs and
    torque limits [N·m], its first finger's actuator, and the thrown object's first dof (or -1)."""

    force_s: float
    arm_dofs: tuple[int, ...]
    torque_limits: NDArray[np.float64]
    finger_actuator: int
    thrown_dof: int


class TorqueTask(SimulatedTask[TorqueParams, TorqueState, TorqueMetrics], name="torque"):
    """``task = "torque"``."""

    def validate(self, scenario: Scenario[TorqueParams]) -> None:
        p = scenario.params
        src = scenario.source
        side = p.force.arm
        for i, step in enumerate(p.steps):
            if step.arm != side:
                raise ScenarioError(f"{src}: key 'steps[{i}].arm': only the force arm ('{side}') moves under "
                                    f"torque control; the other holds")
        for i, w in enumerate(p.walls):
            _check_wall(src, i, w)
        for i, s in enumerate(p.sponges):
            if min(s.size_m[:2]) > GRIPPER_OPENING_M - 0.01:
                raise ScenarioError(f"{src}: key 'sponges[{i}].size_m': the gripper opens {GRIPPER_OPENING_M:g} m; "
                                    f"a sponge {min(s.size_m[:2]):g} m across does not fit between the pads "
                                    "with 1 cm to spare")
        bricks = {b.name for b in p.bricks}
        if p.throw is not None:
            if p.throw.object not in bricks:
                raise ScenarioError(f"{src}: key 'throw.object': no brick named '{p.throw.object}'; "
                                    f"valid: {', '.join(sorted(bricks)) or '(none)'}")
            if p.throw.wall not in {w.name for w in p.walls}:
                raise ScenarioError(f"{src}: key 'throw.wall': no wall named '{p.throw.wall}'")
            if not any(ph.release for ph in p.force.phases):
                raise ScenarioError(f"{src}: key 'force.phases': a throw needs a phase with release = true")
        if p.wipe is not None and p.wipe.object not in {s.name for s in p.sponges}:
            raise ScenarioError(f"{src}: key 'wipe.object': no sponge named '{p.wipe.object}'")
        self._world(scenario)
        last = next((s for s in reversed(p.steps) if s.xyz_m is not None), None)
        if last is None or last.xyz_m is None or last.rpy is None:
            raise ScenarioError(f"{src}: key 'steps': the force stage starts from the last step's pose; "
                                "give at least one step with xyz_m and rpy")
        y = last.xyz_m[1]
        # Each stop must lie ahead of the hand. One beyond the arm's reach is not bad input but a result, as
        # the lab met it: the hand never gets there, the phase runs out its max_s (phases_timed_out).
        for i, ph in enumerate(p.force.phases):
            if ph.stop_y_m is None:
                continue
            key = f"force.phases[{i}].stop_y_m"
            if (ph.stop_y_m - y) * ph.force_n[1] <= 0:
                raise ScenarioError(f"{src}: key '{key}': the hand starts this phase at y = {y:g} m and force_n[1] = "
                                    f"{ph.force_n[1]:g} N pushes it away from stop_y_m = {ph.stop_y_m:g} m")
            y = ph.stop_y_m

    def _world(self, scenario: Scenario[TorqueParams]) -> tuple[table.World, mujoco.MjModel]:
        try:
            return build_world(scenario)
        except ModelError as err:
            raise ModelError(f"{scenario.source}: the objects do not build: {err}") from err

    def build(self, scenario: Scenario[TorqueParams]) -> Built[TorqueState]:
        """The world, the step timeline (IK), the force controller, the logger.

        Raises:
            UnreachablePose: a step's pose cannot be reached (nothing has moved).
        """
        p = scenario.params
        side = p.force.arm
        robot = ik_model()
        timelines, t_end, _ = plan_sequence(robot, arm_qpos(robot, robot.qpos0), p.steps)
        force_s = t_end + p.force_delay_s
        q_robot = arm_qpos(robot, robot.qpos0)[joint_qpos_indices(robot, side)].copy()
        at_force = ArmSequence(side, timelines[side], q_robot).reference(force_s)[0]
        reference_quat = commanded_orientation(robot, side, at_force)
        world, model = build_world(scenario, reference_quat)
        q_start = arm_qpos(model, model.qpos0)
        stage = ForceStage(force_s, p.force.phases, p.force.cycles, p.force.gains, p.force.compensate,
                           p.force.follow_s, reference_quat)
        servo = ArmSequence(side, timelines[side], q_start[joint_qpos_indices(model, side)].copy())
        arm = (NativeTorqueArm if p.force.law == "mujoco" else TorqueArm)(side, servo.reference, stage)
        fingers = TorqueGripper(timelines[side], arm)
        controllers: dict[str, Controller] = {f"{side}_arm": arm, f"{side}_gripper": fingers}
        native = None if p.force.law == "python" else (
            "with force.law = \"mujoco\" MuJoCo runs the torque law in the arm's actuators; a controller of "
            "yours drives the seven motors of force.law = \"python\" (set it in the file)")
        handouts = {f"{side}_arm": Handout(reference=lambda t: JointReference(*arm.reference(t)), settings=stage,
                                           refuse=native),
                    f"{side}_gripper": Handout(reference=lambda t: GripperReference(fingers.sequence.target(t)))}
        watch: dict[str, tuple[Sequence[int], Sequence[int]]] = dict(table.arm_contact_pairs(model))
        both_arms = watch["arm_table"][0]
        bodies: list[str] = []
        positions: list[str] = []
        if p.throw is not None:
            wall = next(w for w in p.walls if w.name == p.throw.wall)
            wall_geoms = [model.geom(name).id for name, _, _ in wall_bricks(wall)]
            watch["arm_wall"] = (both_arms, wall_geoms)
            watch["thrown_wall"] = ([model.geom(p.throw.object).id], wall_geoms)
            watch["thrown_table"] = ([model.geom(p.throw.object).id], [model.geom(table.SUPPORT_GEOM).id])
            positions.append("thrown_wall")
            bodies += [p.throw.object] + [name for name, _, _ in wall_bricks(wall)]
        if p.wipe is not None:
            watch["sponge_table"] = ([model.geom(p.wipe.object).id], [model.geom(table.SUPPORT_GEOM).id])
            pads = subtree_geoms(model, f"{side}/hand")
            watch["sponge_hand"] = ([model.geom(p.wipe.object).id], pads)
            positions.append("sponge_table")
            bodies.append(p.wipe.object)
        starts = FreeStarts.of(model, (*p.bricks, *p.sponges))

        def initial_state(model: mujoco.MjModel, data: mujoco.MjData, seed: int) -> None:
            data.qpos[:] = q_start
            starts.apply(data, seed)

        other = "right" if side == "left" else "left"
        logger = TrajectoryLogger(sites=(f"{side}/tcp", f"{other}/tcp"), bodies=tuple(bodies), watch_contacts=watch,
                                  contact_forces=p.wipe is not None, contact_positions=positions,
                                  actuator_forces=True)  # the joint torques applied, whoever computed them
        episode = Episode(model, mujoco.MjData(model), p.duration_s, p.control_dt_s, initial_state, [logger],
                          changes=world.changes, groups=world.groups)
        state = TorqueState(
            force_s=force_s, arm_dofs=tuple(joint_dof_indices(model, side)),
            torque_limits=np.array([PEAK_TORQUE_NM[j] for j in ARM_JOINTS]),
            finger_actuator=model.actuator(f"{side}/finger_left").id,
            thrown_dof=int(model.jnt_dofadr[model.joint(p.throw.object).id]) if p.throw is not None else -1)
        return Built(world.spec, episode, controllers, logger, state, handouts=handouts)

    def measure(self, params: TorqueParams, state: TorqueState, log: Arrays,
                baselines: Sequence[RowRun] = ()) -> Measured[TorqueMetrics]:
        """Saturation, contacts, and the throw's or the wipe's metrics, from the log."""
        p, arrays = params, log
        side = p.force.arm
        other = "right" if side == "left" else "left"
        t = arrays["time"]
        force_s = state.force_s
        torque = arrays["qfrc_actuator"][:, list(state.arm_dofs)]  # each tick's first step, as applied (clamped)
        saturated = np.any(np.abs(torque) >= state.torque_limits - 1e-9, axis=1)
        other_tcp = arrays[f"pos/{other}/tcp"]
        grip = arrays["ctrl"][:, state.finger_actuator]
        after = t >= force_s - 1e-9  # from the force stage's start to the run's end
        is_open = grip >= FINGER_OPEN_M - 1e-12
        was_closed = np.concatenate([[False], ~is_open[:-1]])
        opened = np.flatnonzero(after & is_open & was_closed)  # the gripper opening round what it held
        release_k = int(opened[0]) if opened.size else None
        phases_run, force_end_s, timeouts = force_phases(arrays, p, side, force_s)
        pushing = after & (t <= force_end_s + 1e-9)
        return Measured(TorqueMetrics(
            arm_arm_contacts=int(arrays["contacts/arm_arm"].max()),
            arm_table_contacts=int(arrays["contacts/arm_table"].max()),
            saturated_ticks=int(np.count_nonzero(saturated)),
            saturated_fraction=float(np.mean(saturated)),
            force_stage_s=round(force_s, 9),
            force_stage_end_s=round(force_end_s, 9),
            phases_run=phases_run,
            phases_timed_out=timeouts,
            other_arm_drift_m=float(np.linalg.norm(other_tcp - other_tcp[0], axis=1).max()),
            duration_s=round(float(t[-1]), 9),
            peak_torque_Nm={j: float(np.abs(torque[:, k]).max()) for k, j in enumerate(ARM_JOINTS)},
            throw=_throw_metrics(p, state.thrown_dof, arrays, release_k) if p.throw is not None else None,
            wipe=_wipe_metrics(p, arrays, pushing) if p.wipe is not None else None,
        ))

    def for_agent(self, scenario: Scenario[TorqueParams]) -> Scenario[TorqueParams]:
        """An agent drives the arm's seven motors, as a controller of the user's does: the Python law's
        actuators, deciding every physics step (MuJoCo's law has switches and a feed-forward instead)."""
        p = scenario.params
        if p.force.law == "python":
            return scenario
        step_s = p.physics.timestep_s if p.physics.timestep_s is not None else TABLE_TIMESTEP_S
        return scenario.with_params(dataclasses.replace(
            p, force=dataclasses.replace(p.force, law="python"), control_dt_s=step_s))

    def summary(self, params: TorqueParams, metrics: TorqueMetrics) -> str:
        m = metrics
        parts = [f"{m.saturated_ticks} saturated ticks"]
        if m.throw is not None:
            parts.insert(0, f"{m.throw.bricks_knocked} of {m.throw.wall_bricks} wall bricks knocked, released at "
                            f"{m.throw.release_speed_m_s or 0.0:.2f} m/s")
        if m.wipe is not None:
            parts.insert(0, f"swept {m.wipe.coverage_fraction * 100:.0f} % of the region, normal force "
                            f"{m.wipe.normal_force_mean_N or 0.0:.1f} N mean, tilt up to "
                            f"{m.wipe.sponge_tilt_max_deg:.1f}°")
        return "; ".join(parts)

    def write_files(self, params: TorqueParams, out_dir: Path, outcome: Outcome[Any, TorqueMetrics]) -> list[str]:
        m = outcome.measured.metrics
        if params.wipe is None:
            return []
        t = outcome.log["time"]
        strokes = (t >= m.force_stage_s - 1e-9) & (t <= m.force_stage_end_s + 1e-9)
        grid, _ = coverage_grid(params.wipe, outcome.log, strokes)
        seconds = (grid * params.control_dt_s).astype(np.float64)
        return [plots.plot_coverage(seconds, params.wipe.region_m, params.wipe.cell_m, out_dir)]


def force_phases(arrays: Arrays, p: TorqueParams, side: str, force_s: float) -> tuple[int, float, int]:
    """How many force phases ended within the run, when the force stage ended [s] (the run's end if it did
    not), and how many phases ended by timing out rather than at their stop: replayed from the logged TCP
    track with the controller's own rule (the hand passing each stop the way its force pushes, or the phase
    timing out)."""
    t, y = arrays["time"], arrays[f"pos/{side}/tcp"][:, 1]
    k, started, timeouts = 0, force_s, 0
    total = len(p.force.phases) * p.force.cycles
    for i in np.flatnonzero(t >= force_s - 1e-9):
        while k < total:
            ph = p.force.phases[k % len(p.force.phases)]
            timed_out = t[i] - started >= ph.max_s - 1e-9
            passed = ph.stop_y_m is not None and ((y[i] <= ph.stop_y_m) if ph.force_n[1] < 0 else (y[i] >= ph.stop_y_m))
            if not (timed_out or passed):
                break
            k, started, timeouts = k + 1, float(t[i]), timeouts + int(timed_out and not passed)
            if ph.release:  # a release ends the force stage: the arm follows through, then holds
                return k, started, timeouts
        if k >= total:
            return k, started, timeouts
    return k, float(t[-1]), timeouts


def _throw_metrics(p: TorqueParams, thrown_dof: int, arrays: Arrays, release_k: int | None) -> ThrowMetrics:
    assert p.throw is not None
    wall = next(w for w in p.walls if w.name == p.throw.wall)
    bricks = wall_bricks(wall)
    pos = np.stack([arrays[f"pos/{name}"] for name, _, _ in bricks], axis=1)  # (n, bricks, 3)
    settled = min(int(np.searchsorted(arrays["time"], WALL_SETTLE_S)), len(pos) - 1)
    start, end = pos[settled], pos[-1]
    length, _, height = wall.brick_size_m
    moved = np.linalg.norm(end - start, axis=1)
    lowered = start[:, 2] - end[:, 2]
    knocked = (moved > length / 2) | (lowered > height / 4)
    hits = arrays["contacts/thrown_wall"]
    touched = np.flatnonzero(hits > 0)
    release_speed = release_y = along = touch_height = None
    if release_k is not None:
        release_speed = float(np.linalg.norm(arrays["qvel"][release_k, thrown_dof:thrown_dof + 3]))
        release_y = float(arrays[f"pos/{p.throw.object}"][release_k, 1])
    first = int(touched[0]) if touched.size else len(arrays["time"]) - 1
    if touched.size:
        ticks, points = arrays["contact_tick/thrown_wall"], arrays["contact_pos/thrown_wall"]
        point = points[ticks == first].mean(axis=0)
        yaw = math.radians(wall.yaw_deg)
        direction = np.array([math.cos(yaw), math.sin(yaw)])
        along = float((point[:2] - np.asarray(wall.origin_m[:2])) @ direction)
        touch_height = float(point[2] - wall.origin_m[2])
    return ThrowMetrics(
        wall_bricks=len(bricks),
        bricks_knocked=int(np.count_nonzero(knocked)),
        knocked_fraction=float(np.mean(knocked)),
        arm_wall_contacts=int(arrays["contacts/arm_wall"].max()),
        wall_hit=bool(touched.size),
        released=release_k is not None,
        release_speed_m_s=release_speed,
        release_y_m=release_y,
        first_touch_along_m=along,
        first_touch_height_m=touch_height,
        wall_settle_m=float(np.linalg.norm(start - pos[0], axis=1).max()),
        # the wall stood still from settling until the brick came (nothing else knocked it): up to the last tick
        # before the first logged contact, which may have begun in the substeps leading to that tick (at 10 ms
        # ticks the brick pushes the wall up to 2.5 mm before its first contact is logged)
        wall_moved_before_hit_m=float(np.linalg.norm(pos[settled: max(first, settled + 1)] - start, axis=2).max()),
        thrown_on_table=bool(arrays["contacts/thrown_table"][-1] > 0),
    )


def coverage_grid(w: WipeConfig, arrays: Arrays, during: NDArray[np.bool_]) -> tuple[NDArray[np.int64], float]:
    """Ticks each cell of the region spent under the sponge's contact patch during the ticks ``during`` (the
    strokes), and the covered fraction.

    A tick's patch is the convex hull of its sponge–table contact points (the polygon MuJoCo's box–box
    contacts outline); a cell is under it when its centre is inside. With fewer than three points (an edge
    or corner down), the cells holding the points count. Ticks with four points in convex position (the
    sponge flat on the table: nearly all of them) are tested all at once with half-planes; the others one by
    one against the half-planes of their convex hull (``convex_hull``)."""
    x0, x1, y0, y1 = w.region_m
    nx, ny = max(1, round((x1 - x0) / w.cell_m)), max(1, round((y1 - y0) / w.cell_m))
    cx = x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx
    cy = y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny
    centres = np.stack(np.meshgrid(cx, cy, indexing="ij"), axis=-1).reshape(-1, 2)
    counts = np.zeros(nx * ny, dtype=np.int64)
    ticks, points = arrays["contact_tick/sponge_table"], arrays["contact_pos/sponge_table"][:, :2]
    keep = during[ticks]
    ticks, points = ticks[keep], points[keep]
    _, first, size = np.unique(ticks, return_index=True, return_counts=True)
    quad = np.zeros(len(first), dtype=bool)
    if np.any(size == 4):
        k = np.flatnonzero(size == 4)
        corners = points[first[k][:, None] + np.arange(4)]  # (q, 4, 2)
        rel = corners - corners.mean(axis=1, keepdims=True)
        order = np.argsort(np.arctan2(rel[..., 1], rel[..., 0]), axis=1)  # anticlockwise about the centroid
        corners = np.take_along_axis(corners, order[..., None], axis=1)
        edges = np.roll(corners, -1, axis=1) - corners
        turn = edges[..., 0] * np.roll(edges, -1, axis=1)[..., 1] - edges[..., 1] * np.roll(edges, -1, axis=1)[..., 0]
        convex = np.all(turn > 0.0, axis=1)
        quad[k[convex]] = True
        corners, edges = corners[convex], edges[convex]
        for chunk in range(0, len(corners), 512):  # (chunk, 4 edges, cells) half-plane tests
            c, e = corners[chunk:chunk + 512, :, None, :], edges[chunk:chunk + 512, :, None, :]
            px, py = centres[None, None, :, 0], centres[None, None, :, 1]
            side = e[..., 0] * (py - c[..., 1]) - e[..., 1] * (px - c[..., 0])
            counts += np.all(side >= 0.0, axis=1).sum(axis=0)
    for start, n in zip(first[~quad], size[~quad]):
        group = points[start:start + n]
        inside = np.zeros(len(centres), dtype=bool)
        hull = convex_hull(group)
        if len(hull) >= 3:  # half-planes: left of (or on) every edge of the anticlockwise hull
            e = np.roll(hull, -1, axis=0) - hull
            side = (e[:, None, 0] * (centres[None, :, 1] - hull[:, None, 1])
                    - e[:, None, 1] * (centres[None, :, 0] - hull[:, None, 0]))
            inside = np.all(side >= 0.0, axis=0)
        else:  # fewer than three points, or all on one line: an edge or a corner down
            ix = np.floor((group[:, 0] - x0) / (x1 - x0) * nx).astype(int)
            iy = np.floor((group[:, 1] - y0) / (y1 - y0) * ny).astype(int)
            ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
            inside[ix[ok] * ny + iy[ok]] = True
        counts += inside
    grid = counts.reshape(nx, ny)
    return grid, float(np.mean(grid > 0))


def convex_hull(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """The vertices of the convex hull of 2-D points, anticlockwise, without points on its edges (Andrew's
    monotone chain); fewer than three vertices when the points are fewer or all on one line. A wipe tick's
    contact patch has at most eight points: this needs no SciPy import (its ``ConvexHull`` answers the same,
    and the tests check it against it)."""
    pts = sorted(set(map(tuple, np.asarray(points, dtype=float).reshape(-1, 2).tolist())))
    if len(pts) < 3:
        return np.array(pts, dtype=float).reshape(-1, 2)

    def chain(ordered: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in ordered:  # keep only left turns
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0.0:
                out.pop()
            out.append(p)
        return out

    lower, upper = chain(pts), chain(pts[::-1])
    hull = lower[:-1] + upper[:-1]
    return np.array(hull if len(hull) >= 3 else hull[:2], dtype=float).reshape(-1, 2)


def _wipe_metrics(p: TorqueParams, arrays: Arrays, after: NDArray[np.bool_]) -> WipeMetrics:
    """The wipe's metrics; ``after`` marks the ticks of the force stage (the strokes)."""
    assert p.wipe is not None
    _, covered = coverage_grid(p.wipe, arrays, after)
    touching = arrays["contacts/sponge_table"] > 0
    force = arrays["contact_force/sponge_table"]
    pressed = after & touching
    quat = arrays[f"quat/{p.wipe.object}"]
    # the sponge's tilt: the angle between its own z axis and the world's, from its orientation (w, x, y, z)
    z_up = 1.0 - 2.0 * (quat[:, 1] ** 2 + quat[:, 2] ** 2)
    tilt = np.degrees(np.arccos(np.clip(z_up, -1.0, 1.0)))
    held = arrays["contacts/sponge_hand"] > 0
    return WipeMetrics(
        coverage_fraction=covered,
        normal_force_mean_N=float(force[pressed].mean()) if pressed.any() else None,
        normal_force_min_N=float(force[pressed].min()) if pressed.any() else None,
        normal_force_max_N=float(force[pressed].max()) if pressed.any() else None,
        contact_fraction=float(np.mean(touching[after])) if after.any() else 0.0,
        sponge_tilt_max_deg=float(tilt.max()),
        sponge_held_at_end=bool(held[-1]),
        wipe_s=round(float(np.count_nonzero(after)) * p.control_dt_s, 9),
    )
