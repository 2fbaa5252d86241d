"""The interaction lab's position-control tasks: pick-and-place and the brick pass (``task = "manipulate"``).

The scenario's steps are solved with mink and played through the arms' joint position servos, one
controller per actuator group (each arm, each gripper; ``[controllers]`` may set a group to ``hold``); the
brick is held by the grippers' contact friction alone. Everything the success criteria use is measured from
MuJoCo's contacts and the brick's pose (``dezniro.metrics.manipulation``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from dezniro.control.plugin import GripperReference, Handout, JointReference
from dezniro.control.sequence import ArmSequence, GripperSequence, StepConfig, plan_sequence
from dezniro.errors import ModelError, ScenarioError
from dezniro.metrics import manipulation
from dezniro.metrics.record import MetricsRecord, family
from dezniro.names import compile_spec, names, resolve
from dezniro.robots.actuators import ArmActuation
from dezniro.robots.denir import ARM_JOINTS, ARMS, DenirConfig, arm_qpos, joint_qpos_indices, pad_geoms
from dezniro.scenario import Scenario
from dezniro.scenes import table
from dezniro.scenes.objects import (
    BrickConfig,
    FreeStarts,
    ObjectsConfig,
    SphereConfig,
    SpongeConfig,
    WallConfig,
)
from dezniro.sim.episode import Episode
from dezniro.sim.loop import Controller
from dezniro.sim.observers import TrajectoryLogger
from dezniro.tasks.base import (
    Arrays,
    Built,
    Measured,
    RowRun,
    SimulatedTask,
    SimulationParams,
    compile_checked,
)


@dataclass(frozen=True)
class GoalConfig:
    """Which object must end where: a site of the world (the lab's circles are ``circle_blue``,
    ``circle_red``, ``circle_green``), and how many times it is meant to be put down on the table (the metric
    ``placements_as_planned`` says whether ``landings`` equals it)."""

    target: str
    object: str = "brick"
    placements: int = field(default=1, metadata={"min": 1, "max": 100})


@dataclass(frozen=True)
class TableRobotConfig:
    """DE NIRO at the table (its base fixed): the arms' actuator set."""

    arms: ArmActuation = "position"


@dataclass(frozen=True, kw_only=True)
class ManipulateParams(SimulationParams):
    """The manipulation task's keys: the robot, the objects, the goal and the steps (each arm's and gripper's
    timeline; ``[controllers]``, a key of every file, may set a group to ``hold`` or to a controller of the
    user's, which is handed the timeline as its reference)."""

    goal: GoalConfig
    steps: tuple[StepConfig, ...] = field(metadata={"min_len": 1})
    denir: TableRobotConfig = TableRobotConfig()
    bricks: tuple[BrickConfig, ...] = ()
    walls: tuple[WallConfig, ...] = ()
    sponges: tuple[SpongeConfig, ...] = ()
    spheres: tuple[SphereConfig, ...] = ()

    def objects(self) -> ObjectsConfig:
        """The objects to build."""
        return ObjectsConfig(self.bricks, self.walls, self.sponges, self.spheres)

    def robot(self) -> DenirConfig:
        """DE NIRO as this task builds it."""
        return DenirConfig(arms=self.denir.arms, base="fixed")


def probes(p: ManipulateParams) -> manipulation.Probes:
    """What the manipulation metrics watch in this world: the goal's object, the table, the pads."""
    return manipulation.Probes(object=p.goal.object, support=table.SUPPORT_GEOM, floor=table.FLOOR_GEOM,
                               grippers={side: pad_geoms(side) for side in ARMS})


def watched_contacts(model: mujoco.MjModel, probe: manipulation.Probes) -> dict[str, tuple[Sequence[int], Sequence[int]]]:
    """The contact pairs a table task's logger counts: the probes' (pads, support, floor) and the arms'."""
    geom = {name: [resolve(model, mujoco.mjtObj.mjOBJ_GEOM, name)] for pair in probe.watch().values()
            for name in pair}
    watch: dict[str, tuple[Sequence[int], Sequence[int]]] = {
        key: (geom[a], geom[b]) for key, (a, b) in probe.watch().items()}
    watch.update(table.arm_contact_pairs(model))
    return watch


@dataclass(frozen=True)
class ManipulateMetrics(MetricsRecord):
    """The manipulation task's metrics (``dezniro.metrics.manipulation`` for the object's and the hands'):
    where the object ends and how it got there, the arms' contacts, and each joint's peak torque [N·m]."""

    object: manipulation.ObjectMotion
    arm_arm_contacts: int
    arm_table_contacts: int
    sequence_s: float
    placements_as_planned: bool
    unreachable: bool = False
    peak_torque_Nm: Mapping[str, float] = family("peak_torque_{}_Nm")


@dataclass(frozen=True)
class ManipulateState:
    """What the measurement needs of the build: the goal's position on the table [m], when the sequence ends
    [s], and each arm joint's dof address by ``<side>_<joint>``."""

    target_xy_m: tuple[float, float]
    sequence_s: float
    dofs: Mapping[str, int]


def joint_reference(arm: ArmSequence) -> Callable[[float], JointReference]:
    """An arm's timeline as the reference a user's controller of that arm is handed."""
    return lambda t: JointReference(*arm.reference(t))


def gripper_reference(gripper: GripperSequence) -> Callable[[float], GripperReference]:
    """A gripper's timeline as the reference a user's controller of that gripper is handed."""
    return lambda t: GripperReference(gripper.target(t))


class ManipulateTask(SimulatedTask[ManipulateParams, ManipulateState, ManipulateMetrics], name="manipulate"):
    """``task = "manipulate"``."""

    def validate(self, scenario: Scenario[ManipulateParams]) -> None:
        p = scenario.params
        src = scenario.source
        groups = table.build(p.robot(), ObjectsConfig()).groups
        for group in scenario.common.controllers:
            if group not in groups:
                raise ScenarioError(f"{src}: key 'controllers.{group}': no such actuator group; "
                                    f"valid: {', '.join(groups)}")
        free = [o.name for o in p.bricks] + [o.name for o in p.sponges]
        names_seen = p.objects().names()
        dupes = sorted({n for n in names_seen if names_seen.count(n) > 1})
        if dupes:
            raise ScenarioError(f"{src}: key 'bricks': two objects are named '{dupes[0]}'")
        if p.goal.object not in free:
            raise ScenarioError(f"{src}: key 'goal.object': '{p.goal.object}' is not a brick or sponge of the file; "
                                f"valid: {', '.join(free) or '(none: add a [[bricks]] table)'}")
        for i, step in enumerate(p.steps):
            if step.xyz_m is None and step.gripper is None:
                continue
            group = f"{step.arm}_gripper" if step.gripper else f"{step.arm}_arm"
            if scenario.common.controllers.get(group) == "hold":
                raise ScenarioError(f"{src}: key 'steps[{i}].arm': the {group} group holds "
                                    f"(controllers.{group} = 'hold'), so this step would never run")
            if group.endswith("_arm") and p.denir.arms != "position" and group not in scenario.common.controllers:
                raise ScenarioError(f"{src}: key 'denir.arms': the steps play through joint position servos, "
                                    f"not {p.denir.arms} actuators; set controllers.{group} = 'hold' or use "
                                    "'position'")
        world = table.build(p.robot(), p.objects())
        try:
            model = compile_spec(world.spec)
        except ModelError as err:
            raise ModelError(f"{src}: the objects do not build: {err}") from err
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, p.goal.target) < 0:
            valid = ", ".join(n for n in names(model, mujoco.mjtObj.mjOBJ_SITE) if n.startswith("circle"))
            raise ScenarioError(f"{src}: key 'goal.target': no site named '{p.goal.target}'; the table's: {valid}")
        compile_checked(world.spec, scenario, p.control_dt_s)

    def build(self, scenario: Scenario[ManipulateParams]) -> Built[ManipulateState]:
        """Build the world, solve the sequence, give each group its controller, wire the contact probes.

        Raises:
            UnreachablePose: a step's pose cannot be reached (nothing has moved).
        """
        p = scenario.params
        world = table.build(p.robot(), p.objects())
        model = compile_checked(world.spec, scenario, p.control_dt_s)
        q_arms = arm_qpos(model, model.qpos0)
        scratch = mujoco.MjData(model)
        scratch.qpos[:] = q_arms
        mujoco.mj_forward(model, scratch)
        target_xy = scratch.site(p.goal.target).xpos[:2].copy()
        timelines, t_end, _ = plan_sequence(model, scratch.qpos.copy(), p.steps)
        controllers: dict[str, Controller] = {}
        handouts: dict[str, Handout] = {}
        for side in ARMS:  # a group the file sets to hold, or to a controller of the user's, is replaced later
            arm = ArmSequence(side, timelines[side], q_arms[joint_qpos_indices(model, side)].copy())
            gripper = GripperSequence(timelines[side])
            controllers[f"{side}_arm"], controllers[f"{side}_gripper"] = arm, gripper
            handouts[f"{side}_arm"] = Handout(reference=joint_reference(arm))
            handouts[f"{side}_gripper"] = Handout(reference=gripper_reference(gripper))
        watch = watched_contacts(model, probes(p))
        starts = FreeStarts.of(model, (*p.bricks, *p.sponges))

        def initial_state(model: mujoco.MjModel, data: mujoco.MjData, seed: int) -> None:
            data.qpos[:] = q_arms
            starts.apply(data, seed)

        logger = TrajectoryLogger(sites=(p.goal.object, "left/tcp", "right/tcp"), bodies=(p.goal.object,),
                                  watch_contacts=watch, actuator_forces=True)
        episode = Episode(model, mujoco.MjData(model), p.duration_s, p.control_dt_s, initial_state, [logger],
                          changes=world.changes, groups=world.groups)
        dofs = {f"{side}_{j}": int(model.jnt_dofadr[model.joint(f"{side}/{j}").id]) for side in ARMS
                for j in ARM_JOINTS}
        state = ManipulateState((float(target_xy[0]), float(target_xy[1])), float(t_end), dofs)
        return Built(world.spec, episode, controllers, logger, state, handouts=handouts)

    def measure(self, params: ManipulateParams, state: ManipulateState, log: Arrays,
                baselines: Sequence[RowRun] = ()) -> Measured[ManipulateMetrics]:
        """The task metrics from the logged contacts, the object's pose and the actuator forces."""
        p = params
        motion = manipulation.measure(log, probes(p), state.target_xy_m, p.control_dt_s)
        qfrc = log["qfrc_actuator"]  # servo plus gravity compensation, from the actuator forces after each solve
        contradiction = None
        if motion.landings != p.goal.placements:  # the file's own declaration, which no criterion may forget
            contradiction = (f"goal.placements = {p.goal.placements}, but the {p.goal.object} was put down "
                             f"{motion.landings} time(s)")
        return Measured(ManipulateMetrics(
            object=motion,
            arm_arm_contacts=int(log["contacts/arm_arm"].max()),
            arm_table_contacts=int(log["contacts/arm_table"].max()),
            sequence_s=round(state.sequence_s, 9),
            placements_as_planned=motion.landings == p.goal.placements,
            peak_torque_Nm={key: float(np.abs(qfrc[:, dof]).max()) for key, dof in state.dofs.items()},
        ), contradiction=contradiction)

    def summary(self, params: ManipulateParams, metrics: ManipulateMetrics) -> str:
        m, o = metrics, metrics.object
        return (f"{params.goal.object} ends {o.brick_target_error_m * 100:.1f} cm from {params.goal.target}, "
                f"tilted {o.brick_tilt_deg:.1f}°; lifts {o.lifts}, landings {o.landings}; arm contacts "
                f"{m.arm_arm_contacts} arm-arm, {m.arm_table_contacts} arm-table")
