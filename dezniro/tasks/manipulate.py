"""The interaction lab's position-control tasks: pick-and-place and the brick pass (``task = "manipulate"``).

The scenario's steps are solved with mink and played through the arms' joint position servos, one
controller per actuator group (each arm, each gripper; ``[controllers]`` may set a group to ``hold``); the
brick is held by the grippers' contact friction alone. Everything the success criteria use is measured from
MuJoCo's contacts and the brick's pose (``dezniro.metrics.manipulation``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import mujoco
import numpy as np

from dezniro.control.groups import GroupedController
from dezniro.control.sequence import ArmSequence, GripperSequence, StepConfig, plan_sequence
from dezniro.errors import ScenarioError
from dezniro.kinematics.ik import UnreachablePose
from dezniro.metrics import manipulation
from dezniro.names import compile_spec, resolve, subtree_geoms
from dezniro.robots.denir import ARM_JOINTS, ARMS, arm_groups, joint_qpos_indices, pad_geoms
from dezniro.scenario import Scenario
from dezniro.scenes.table import CIRCLES_XY_M, BrickPose, build_spec, home_qpos
from dezniro.sim.episode import Episode
from dezniro.sim.loop import Controller
from dezniro.sim.observers import TrajectoryLogger
from dezniro.tasks.base import Arrays, Metrics, RunContext, Setup, SimulationParams, TaskResult, simulate

ArmController = Literal["sequence", "hold"]


@dataclass(frozen=True)
class BrickConfig:
    """Where the brick starts, and the seeded perturbation of its pose (uniform in ±perturb)."""

    start: Literal["blue", "red", "green"] = "blue"
    perturb_xy_m: float = field(default=0.01, metadata={"min": 0.0, "max": 0.05, "unit": "m"})
    perturb_yaw_deg: float = field(default=5.0, metadata={"min": 0.0, "max": 45.0, "unit": "deg"})


@dataclass(frozen=True)
class GoalConfig:
    """Where the brick must end, and how many times it is meant to be put down on the table (the metric
    ``landings`` must equal it)."""

    circle: Literal["blue", "red", "green"]
    placements: int = field(default=1, metadata={"min": 1, "max": 100})


@dataclass(frozen=True, kw_only=True)
class ManipulateParams(SimulationParams):
    """The manipulation task's keys. ``controllers`` names each actuator group's controller: ``sequence``
    (play this arm's steps; the default) or ``hold`` (stay where it starts)."""

    goal: GoalConfig
    steps: tuple[StepConfig, ...] = field(metadata={"min_len": 1})
    brick: BrickConfig = BrickConfig()
    controllers: dict[str, ArmController] = field(default_factory=dict)


def brick_pose(p: ManipulateParams, seed: int) -> BrickPose:
    """The brick's start pose: its circle's centre, perturbed by the seed (seed 0: unperturbed)."""
    x, y = CIRCLES_XY_M[p.brick.start]
    if seed == 0:
        return BrickPose(x, y, 0.0)
    rng = np.random.default_rng(seed)
    dx, dy = rng.uniform(-p.brick.perturb_xy_m, p.brick.perturb_xy_m, 2)
    yaw = math.radians(float(rng.uniform(-p.brick.perturb_yaw_deg, p.brick.perturb_yaw_deg)))
    return BrickPose(x + float(dx), y + float(dy), yaw)


def probes() -> manipulation.Probes:
    """What the manipulation metrics watch in this world."""
    return manipulation.Probes(object="brick", support="table_top", floor="floor",
                               grippers={side: pad_geoms(side) for side in ARMS})


class ManipulateTask:
    """``task = "manipulate"``."""

    name: ClassVar[str] = "manipulate"
    Params: ClassVar[type] = ManipulateParams

    def validate(self, scenario: Scenario[ManipulateParams]) -> None:
        p = scenario.params
        groups = arm_groups()
        for group in p.controllers:
            if group not in groups:
                raise ScenarioError(f"{scenario.source}: key 'controllers.{group}': no such actuator group; "
                                    f"valid: {', '.join(groups)}")
        for i, step in enumerate(p.steps):
            group = f"{step.arm}_gripper" if step.gripper else f"{step.arm}_arm"
            if step.xyz_m is None and step.gripper is None:
                continue
            if p.controllers.get(group, "sequence") != "sequence":
                raise ScenarioError(f"{scenario.source}: key 'steps[{i}].arm': the {group} group holds "
                                    f"(controllers.{group} = 'hold'), so this step would never run")

    def metric_names(self, scenario: Scenario[ManipulateParams]) -> set[str]:
        names = {
            "brick_target_error_m", "brick_tilt_deg", "brick_upside_down", "brick_final_z_m", "lifts", "landings",
            "drops", "unsupported_s", "brick_touched_floor", "arm_arm_contacts", "arm_table_contacts",
            "duration_s", "sequence_s", "both_held_s", "left_touches_after_handover", "right_holds_at_end",
            "unreachable", "placements_as_planned",
        }
        names |= {f"peak_torque_{side}_{j}_Nm" for side in ARMS for j in ARM_JOINTS}
        return names

    def setup(self, scenario: Scenario[ManipulateParams]) -> Setup:
        """Build the world, solve the sequence, give each group its controller, wire the contact probes.

        Raises:
            UnreachablePose: a step's pose cannot be reached (nothing has moved).
        """
        p = scenario.params
        spec = build_spec(brick_pose(p, scenario.seed))
        model = compile_spec(spec)
        q_start = home_qpos(model)
        scratch = mujoco.MjData(model)
        scratch.qpos[:] = q_start
        mujoco.mj_forward(model, scratch)
        timelines, t_end, _ = plan_sequence(model, scratch.qpos.copy(), p.steps)
        groups = arm_groups()
        controllers: dict[str, Controller] = {}
        for side in ARMS:
            if p.controllers.get(f"{side}_arm", "sequence") == "sequence":
                controllers[f"{side}_arm"] = ArmSequence(side, timelines[side],
                                                         q_start[joint_qpos_indices(model, side)].copy())
            if p.controllers.get(f"{side}_gripper", "sequence") == "sequence":
                controllers[f"{side}_gripper"] = GripperSequence(timelines[side])
        probe = probes()
        geom = {name: [resolve(model, mujoco.mjtObj.mjOBJ_GEOM, name)] for pair in probe.watch().values()
                for name in pair}
        arms = {side: subtree_geoms(model, f"{side}/s0") for side in ARMS}
        watch: dict[str, tuple[Sequence[int], Sequence[int]]] = {
            key: (geom[a], geom[b]) for key, (a, b) in probe.watch().items()}
        watch["arm_arm"] = (arms["left"], arms["right"])
        watch["arm_table"] = (arms["left"] + arms["right"], geom[probe.support])

        def initial_state(model: mujoco.MjModel, data: mujoco.MjData, seed: int) -> None:
            data.qpos[:] = q_start

        logger = TrajectoryLogger(sites=("brick", "left/tcp", "right/tcp"), bodies=("brick",),
                                  watch_contacts=watch, actuator_forces=True)
        episode = Episode(model, mujoco.MjData(model), p.duration_s, p.control_dt_s, initial_state, [logger],
                          groups=groups)
        return Setup(spec, episode, GroupedController(groups, controllers), logger, extra={"t_end": t_end})

    def measure(self, scenario: Scenario[ManipulateParams], setup: Setup, arrays: Arrays) -> Metrics:
        """The task metrics from the logged contacts, the brick's pose and the actuator forces."""
        p = scenario.params
        model = setup.episode.model
        metrics: Metrics = dict(manipulation.measure(arrays, probes(), CIRCLES_XY_M[p.goal.circle], p.control_dt_s))
        metrics["arm_arm_contacts"] = int(arrays["contacts/arm_arm"].max())
        metrics["arm_table_contacts"] = int(arrays["contacts/arm_table"].max())
        metrics["sequence_s"] = round(float(setup.extra["t_end"]), 9)
        metrics["unreachable"] = False
        metrics["placements_as_planned"] = metrics["landings"] == p.goal.placements
        # Peak joint torques [N·m] (servo plus gravity compensation), from the replay's actuator forces.
        qfrc = arrays["qfrc_actuator"]
        for side in ARMS:
            for j in ARM_JOINTS:
                dof = int(model.jnt_dofadr[model.joint(f"{side}/{j}").id])
                metrics[f"peak_torque_{side}_{j}_Nm"] = float(np.abs(qfrc[:, dof]).max())
        return metrics

    def run(self, scenario: Scenario[ManipulateParams], ctx: RunContext) -> TaskResult:
        p = scenario.params
        try:
            setup = self.setup(scenario)
        except UnreachablePose as err:
            # The scenario fails before anything moves: reporting a pose the arm cannot take, rather than
            # driving it somewhere else.
            return TaskResult(metrics={"unreachable": True}, hint=str(err), summary=f"unreachable pose: {err}")
        arrays = simulate(setup, scenario, ctx)
        metrics = self.measure(scenario, setup, arrays)
        summary = (f"brick ends {float(metrics['brick_target_error_m']) * 100:.1f} cm from {p.goal.circle}, "  # type: ignore[arg-type]
                   f"tilted {float(metrics['brick_tilt_deg']):.1f}°; lifts {metrics['lifts']}, "  # type: ignore[arg-type]
                   f"landings {metrics['landings']}; arm contacts {metrics['arm_arm_contacts']} arm-arm, "
                   f"{metrics['arm_table_contacts']} arm-table")
        return TaskResult(metrics=metrics, arrays=arrays, spec=setup.spec, summary=summary, sim_time_s=p.duration_s)
