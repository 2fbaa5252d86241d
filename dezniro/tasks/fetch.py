"""DE NIRO as one mobile manipulator (``task = "fetch"``): plan through the arena to the table, drive there,
dock, and pass the brick from where the base really stopped.

The world is the arena with the table scene standing in it (``dezniro.scenes.fetch``); the robot is the
whole DE NIRO with its arms jointed on the driving base (their weight carried through the arm joints: see
``dezniro.control.fetch``). The planner plans from ``start_m`` to a point ``dock.approach_m`` behind the
docking pose, on the map with the table's top as an obstacle; the path then runs straight into the docking
pose along its heading. The docking pose is the table scene's origin (``table``), off by a seeded error
within ±``dock.error_m`` and ±``dock.error_deg`` when the file asks for one. The steps' poses are in the
table's frame, as in the table scene; they are solved when the base has docked, for the robot as it stands.
Everything the criteria use is measured from the log: where the base stopped, the brick's pose, MuJoCo's
contacts.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro import plots
from dezniro.control.fetch import Docking, DockingDrive, PassPlan, fetch_arm, fetch_gripper, settled, wrap
from dezniro.control.plugin import GripperReference, Handout, JointReference, PathReference
from dezniro.control.pure_pursuit import PursuitParams
from dezniro.control.sequence import ArmSequence, GripperSequence, StepConfig, Timeline, layout
from dezniro.errors import ScenarioError
from dezniro.kinematics.pose2 import Pose2
from dezniro.metrics import driving, manipulation
from dezniro.metrics.record import MetricsRecord, family
from dezniro.names import resolve, subtree_geoms
from dezniro.plan.planners import PotentialConfig, PrmConfig, ReferenceConfig, RrtConfig
from dezniro.robots.denir import ARM_JOINTS, ARMS, BASE_ROOT, arm_qpos, joint_qpos_indices, pad_geoms
from dezniro.scenario import Scenario
from dezniro.scenes import fetch, table
from dezniro.scenes.objects import BrickConfig, FreeStarts, ObjectsConfig
from dezniro.sim.episode import Episode
from dezniro.sim.loop import Controller
from dezniro.sim.observers import TrajectoryLogger
from dezniro.tasks.base import (
    Arrays,
    Built,
    Ended,
    Measured,
    Outcome,
    RowRun,
    SimulatedTask,
    SimulationParams,
    compile_checked,
)
from dezniro.tasks.drive import REST_SINK_M, DriveConfig, path_markers
from dezniro.tasks.manipulate import GoalConfig, watched_contacts
from dezniro.tasks.plan import (
    MapConfig,
    PlanMetrics,
    Planned,
    PlannerConfig,
    PlanParams,
    Polygon,
    QueryConfig,
    RobotConfig,
    make_plan,
    plan_summary,
    space_of,
    write_path_csv,
)

Vec2 = tuple[float, float]
FETCH_PLANNERS = ("prm", "rrt-connect", "potential", "reference")


@dataclass(frozen=True)
class TableConfig:
    """Where the table scene stands in the arena: its origin (where DE NIRO stands at the table in the table
    scene, facing it along +x) [m], and that frame's heading [deg]. DE NIRO docks there."""

    xy_m: Vec2 = field(metadata={"min": -1e4, "max": 1e4, "unit": "m"})
    yaw_deg: float = field(default=0.0, metadata={"min": -180.0, "max": 180.0, "unit": "deg"})

    def pose(self) -> Pose2:
        """The table frame's pose in the arena."""
        return Pose2(self.xy_m[0], self.xy_m[1], math.radians(self.yaw_deg))


@dataclass(frozen=True)
class DockConfig:
    """Docking: the straight approach's length [m]; the tolerances within which the base, at rest, has
    docked [m, deg]; a seeded error of the pose the base aims for (uniform within ±``error_m`` along each of
    the table frame's axes and ±``error_deg``, for every seed); how long the arms take from the tuck to
    Baxter's neutral pose once docked [s]."""

    approach_m: float = field(default=1.2, metadata={"gt": 0.0, "max": 5.0, "unit": "m"})
    tolerance_m: float = field(default=0.05, metadata={"gt": 0.0, "max": 0.5, "unit": "m"})
    tolerance_deg: float = field(default=2.0, metadata={"gt": 0.0, "max": 30.0, "unit": "deg"})
    error_m: float = field(default=0.0, metadata={"min": 0.0, "max": 0.2, "unit": "m"})
    error_deg: float = field(default=0.0, metadata={"min": 0.0, "max": 10.0, "unit": "deg"})
    untuck_s: float = field(default=3.0, metadata={"gt": 0.0, "max": 60.0, "unit": "s"})


@dataclass(frozen=True, kw_only=True)
class FetchParams(SimulationParams):
    """The fetch's keys: the arena (map, robot's footprint, start, planner and its section), the drive, the
    table's placement, the docking, the brick and the goal, and the brick pass's steps (table frame)."""

    map: MapConfig
    start_m: Vec2 = field(metadata={"min": -1e4, "max": 1e4, "unit": "m"})
    planner: PlannerConfig
    table: TableConfig
    goal: GoalConfig
    steps: tuple[StepConfig, ...] = field(metadata={"min_len": 1})
    robot: RobotConfig = RobotConfig()
    prm: PrmConfig | None = None
    rrt: RrtConfig | None = None
    potential: PotentialConfig | None = None
    reference: ReferenceConfig | None = None
    drive: DriveConfig = DriveConfig()
    dock: DockConfig = DockConfig()
    bricks: tuple[BrickConfig, ...] = ()

    def objects(self) -> ObjectsConfig:
        """The objects on the table."""
        return ObjectsConfig(self.bricks, (), (), ())

    def aim(self, seed: int) -> Pose2:
        """The docking pose the base aims for: the table frame's, off by the seeded error."""
        d = self.dock
        if d.error_m == 0 and d.error_deg == 0:
            return self.table.pose()
        rng = np.random.default_rng((seed, 0xD0C))
        dx, dy = (float(v) for v in rng.uniform(-d.error_m, d.error_m, 2))
        dyaw = math.radians(float(rng.uniform(-d.error_deg, d.error_deg)))
        return self.table.pose().compose(Pose2(dx, dy, dyaw))

    def plan_params(self, seed: int) -> PlanParams:
        """The planning query: from the start to the approach's start, behind the docking pose."""
        aim = self.aim(seed)
        x, y, _ = aim.apply(np.array([-self.dock.approach_m, 0.0, 0.0]))
        return PlanParams(map=self.map, query=QueryConfig(self.start_m, (float(x), float(y))), planner=self.planner,
                          robot=self.robot, prm=self.prm, rrt=self.rrt, potential=self.potential,
                          reference=self.reference)

    def table_obstacle(self) -> tuple[Polygon, ...]:
        """The table's top on the map, for the planner (the base passes under it only on the approach)."""
        pose = self.table.pose()
        return (tuple((float(p[0]), float(p[1])) for p in (pose.apply(np.array([x, y, 0.0]))
                                                             for x, y in table.top_footprint())),)


@dataclass(frozen=True)
class FetchMetrics(MetricsRecord):
    """The fetch's metrics. The plan's; the drive's: whether and when the base docked (at rest within the
    tolerances of the pose it aimed for) [s], its docking error from the table's docking pose [m, deg] and
    from the pose it aimed for [m], the arm joints' largest departure from their tuck while it drove [rad];
    the brick pass's (``dezniro.metrics.manipulation``), its arms' contacts and when its steps ended [s];
    the robot's contacts with the arena's walls and with the table; and the run's length [s]."""

    plan: PlanMetrics
    docked: bool
    duration_s: float
    time_to_dock_s: float | None = None
    dock_error_m: float | None = None
    dock_heading_error_deg: float | None = None
    dock_aim_error_m: float | None = None
    arm_hold_error_driving_rad: float | None = None
    object: manipulation.ObjectMotion | None = None
    arm_arm_contacts: int | None = None
    arm_table_contacts: int | None = None
    robot_arena_contacts: int | None = None
    robot_table_contacts: int | None = None
    pass_end_s: float | None = None
    unreachable: bool = False
    peak_torque_Nm: Mapping[str, float] = family("peak_torque_{}_Nm")


@dataclass(frozen=True)
class FetchState:
    """What the measurement needs of the build: the plan, the pose the base aimed for, the table's docking
    pose, the green circle's position [m], the steps' length [s], the base's free joint's qpos and dof
    addresses, the arm joints' qpos addresses and tucked angles, their dof addresses by ``<side>_<joint>``,
    and the controllers' pass plan (read after the run only for the step that could not be reached, if one
    could not)."""

    plan_params: PlanParams
    planned: Planned
    aim: Pose2
    nominal: Pose2
    target_xy_m: tuple[float, float]
    steps_s: float
    base_qadr: int
    base_dadr: int
    arm_qadr: tuple[int, ...]
    tucked: tuple[float, ...]
    dofs: Mapping[str, int]
    pass_plan: PassPlan


def docked_index(log: Arrays, aim: Pose2, tolerance_m: float, tolerance_rad: float, qadr: int, dadr: int) -> int | None:
    """The first logged tick at which the base is docked, by ``Docking``'s rule (``settled``) on the log."""
    q, v, t = log["qpos"], log["qvel"], log["time"]
    w, qx, qy, qz = (q[:, qadr + k] for k in range(3, 7))
    yaw = np.arctan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    since = None
    for i in range(len(t)):
        pose = Pose2(float(q[i, qadr]), float(q[i, qadr + 1]), float(yaw[i]))
        done, since = settled(float(t[i]), pose, math.hypot(v[i, dadr], v[i, dadr + 1]), float(v[i, dadr + 5]),
                              aim, tolerance_m, tolerance_rad, since)
        if done:
            return i
    return None


class FetchTask(SimulatedTask[FetchParams, FetchState, FetchMetrics], name="fetch"):
    """``task = "fetch"``."""

    def validate(self, scenario: Scenario[FetchParams]) -> None:
        p, src = scenario.params, scenario.source
        if p.planner.kind not in FETCH_PLANNERS:
            raise ScenarioError(f"{src}: key 'planner.kind': a fetch plans its way with {', '.join(FETCH_PLANNERS)}; "
                                f"got '{p.planner.kind}'")
        free = [b.name for b in p.bricks]
        if p.goal.object not in free:
            raise ScenarioError(f"{src}: key 'goal.object': '{p.goal.object}' is not a brick of the file; "
                                f"valid: {', '.join(free) or '(none: add a [[bricks]] table)'}")
        plan = p.plan_params(scenario.seed)
        original, space = space_of(plan, src, p.drive.safety_margin_m, p.table_obstacle())
        for key, point in (("start_m", plan.query.start_m), ("dock.approach_m", plan.query.goal_m)):
            x0, x1, y0, y1 = original.extent_m
            inside_map = x0 <= point[0] <= x1 and y0 <= point[1] <= y1
            if not inside_map or space.checker.is_occupied(np.array([point]))[0]:
                where = "the approach's start behind the docking pose" if key != "start_m" else "the start"
                raise ScenarioError(f"{src}: key '{key}': {where}, ({point[0]:.2f}, {point[1]:.2f}) m, is not free "
                                    f"for a {p.robot.width_m + 2 * p.drive.safety_margin_m:g} m robot (the map "
                                    "dilated, with the table's top); move the table or the start")
        world, _ = fetch.build(space_of(plan, src)[0], p.table.pose(), p.objects())
        model = compile_checked(world.spec, scenario, p.control_dt_s)
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, p.goal.target) < 0:
            raise ScenarioError(f"{src}: key 'goal.target': no site named '{p.goal.target}'; the table's: "
                                "circle_blue, circle_red, circle_green")

    def build(self, scenario: Scenario[FetchParams]) -> Built[FetchState] | Ended[FetchState, FetchMetrics]:
        """Plan to the approach, build the world, and give each group its controller (see the module's text)."""
        p, seed = scenario.params, scenario.seed
        aim, nominal = p.aim(seed), p.table.pose()
        plan_params = p.plan_params(seed)
        planned = make_plan(plan_params, scenario.source, seed, p.drive.safety_margin_m, p.table_obstacle())
        arena_map, _ = space_of(plan_params, scenario.source)  # the walls: the map's own, without the table
        world, walls = fetch.build(arena_map, nominal, p.objects())
        model = compile_checked(world.spec, scenario, p.control_dt_s)
        q_tuck, q_home = arm_qpos(model, model.qpos0, "tucked"), arm_qpos(model, model.qpos0)
        scratch = mujoco.MjData(model)
        mujoco.mj_kinematics(model, scratch)
        target = scratch.site(p.goal.target).xpos
        arm_qadr = tuple(a for side in ARMS for a in joint_qpos_indices(model, side))
        dofs = {f"{side}_{j}": int(model.jnt_dofadr[model.joint(f"{side}/{j}").id]) for side in ARMS
                for j in ARM_JOINTS}
        docking = Docking(aim, p.dock.tolerance_m, math.radians(p.dock.tolerance_deg))
        pass_plan = PassPlan(model, docking, p.steps, nominal, q_tuck, q_home, p.dock.untuck_s)
        root = model.joint("base/root")
        qadr = int(root.qposadr[0])
        state = FetchState(plan_params, planned, aim, nominal, (float(target[0]), float(target[1])),
                           layout(p.steps)[1], qadr, int(root.dofadr[0]), arm_qadr,
                           tuple(float(q_tuck[a]) for a in arm_qadr), dofs, pass_plan)
        if not len(planned.plan.path):
            plan = planned.plan
            return Ended(state, Measured(FetchMetrics(plan=planned.metrics, docked=False, duration_s=0.0),
                                         hint=f"{plan.failure}: {plan.hint}"))
        path = np.vstack([planned.plan.path, [[aim.x_m, aim.y_m]]])
        heading = path[1] - path[0]
        yaw = float(np.arctan2(heading[1], heading[0]))
        start_qpos = q_tuck.copy()
        start_qpos[qadr:qadr + 3] = [p.start_m[0], p.start_m[1], -REST_SINK_M]
        start_qpos[qadr + 3:qadr + 7] = Pose2(0.0, 0.0, yaw).quat()
        starts = FreeStarts.of(model, p.bricks, nominal)

        def initial_state(model: mujoco.MjModel, data: mujoco.MjData, seed: int) -> None:
            data.qpos[:] = start_qpos
            starts.apply(data, seed)

        wheel = resolve(model, mujoco.mjtObj.mjOBJ_BODY, "base/wheel_left")
        wheel_geom = resolve(model, mujoco.mjtObj.mjOBJ_GEOM, "base/wheel_left")
        radius = float(model.geom_size[wheel_geom][0])
        pursuit = PursuitParams(lookahead_m=p.drive.lookahead_m, speed_m_s=p.drive.speed_m_s,
                                goal_tolerance_m=p.drive.goal_tolerance_m, wheel_radius_m=radius,
                                track_m=2 * abs(float(model.body_pos[wheel][1])),
                                max_wheel_accel_rad_s2=p.drive.max_accel_m_s2 / radius)
        controllers: dict[str, Controller] = {"base": DockingDrive(path, pursuit, pass_plan)}
        handouts = {"base": Handout(reference=lambda t: PathReference(path.copy()))}
        for side in ARMS:
            controllers[f"{side}_arm"] = fetch_arm(side, pass_plan)
            controllers[f"{side}_gripper"] = fetch_gripper(side, pass_plan)
            handouts[f"{side}_arm"] = Handout(reference=arm_reference(pass_plan, side))
            handouts[f"{side}_gripper"] = Handout(reference=gripper_reference(pass_plan, side))
        watch = watched_contacts(model, probes(p))
        robot = subtree_geoms(model, BASE_ROOT)
        watch["robot_arena"] = (robot, [resolve(model, mujoco.mjtObj.mjOBJ_GEOM, w) for w in walls])
        watch["robot_table"] = (robot, [model.geom(table.SUPPORT_GEOM).id])
        logger = TrajectoryLogger(sites=(p.goal.object, "base/center", "left/tcp", "right/tcp"),
                                  bodies=(p.goal.object,), watch_contacts=watch, actuator_forces=True)
        episode = Episode(model, mujoco.MjData(model), p.duration_s, p.control_dt_s, initial_state, [logger],
                          changes=world.changes, groups=world.groups)
        markers = path_markers(path)
        return Built(world.spec, episode, controllers, logger, state, lambda t: markers, handouts=handouts)

    def measure(self, params: FetchParams, state: FetchState, log: Arrays,
                baselines: Sequence[RowRun] = ()) -> Measured[FetchMetrics]:
        """The fetch's metrics from the log: the docking from the base's logged pose and speed, the pass from
        the brick's pose and MuJoCo's contacts."""
        p, t = params, log["time"]
        i_dock = docked_index(log, state.aim, p.dock.tolerance_m, math.radians(p.dock.tolerance_deg),
                              state.base_qadr, state.base_dadr)
        arms = log["qpos"][:, list(state.arm_qadr)] - np.array(state.tucked)
        before_dock = arms[: i_dock if i_dock is not None else len(t)]
        qfrc = log["qfrc_actuator"]
        contacts = {key: int(log[f"contacts/{key}"].max())
                    for key in ("arm_arm", "arm_table", "robot_arena", "robot_table")}
        base: dict[str, Any] = {}
        if i_dock is not None:
            pos = log["pos/base/center"][i_dock, :2]
            yaw = float(driving.yaw_of(log["quat/base/center"][i_dock:i_dock + 1])[0])
            base = dict(time_to_dock_s=round(float(t[i_dock]), 9),
                        dock_error_m=float(np.hypot(*(pos - [state.nominal.x_m, state.nominal.y_m]))),
                        dock_heading_error_deg=math.degrees(abs(wrap(yaw - state.nominal.yaw_rad))),
                        dock_aim_error_m=float(np.hypot(*(pos - [state.aim.x_m, state.aim.y_m]))),
                        pass_end_s=round(float(t[i_dock]) + p.dock.untuck_s + state.steps_s, 9))
        metrics = FetchMetrics(
            plan=state.planned.metrics,
            docked=i_dock is not None,
            duration_s=round(float(t[-1]), 9),
            arm_hold_error_driving_rad=float(np.abs(before_dock).max()) if before_dock.size else 0.0,
            object=manipulation.measure(log, probes(p), state.target_xy_m, p.control_dt_s),
            arm_arm_contacts=contacts["arm_arm"], arm_table_contacts=contacts["arm_table"],
            robot_arena_contacts=contacts["robot_arena"], robot_table_contacts=contacts["robot_table"],
            unreachable=state.pass_plan.unreachable is not None,
            peak_torque_Nm={key: float(np.abs(qfrc[:, dof]).max()) for key, dof in state.dofs.items()},
            **base,
        )
        hint = None
        if state.pass_plan.unreachable is not None:
            hint = f"the pass could not be solved from where the base stopped: {state.pass_plan.unreachable}"
        elif i_dock is None:
            hint = "the base never came to rest within the docking tolerances of the pose it aimed for"
        return Measured(metrics, {"target/path": np.vstack([state.planned.plan.path,
                                                            [[state.aim.x_m, state.aim.y_m]]])}, hint=hint)

    def summary(self, params: FetchParams, metrics: FetchMetrics) -> str:
        m = metrics
        if not m.docked or m.dock_error_m is None or m.dock_heading_error_deg is None:
            return plan_summary(m.plan) + "; the base did not dock"
        o = m.object
        passed = (f"; {params.goal.object} ends {o.brick_target_error_m * 100:.1f} cm from {params.goal.target}, "
                  f"tilted {o.brick_tilt_deg:.1f}°" if o is not None else "")
        return (plan_summary(m.plan) + f"; docked at {m.time_to_dock_s} s, {m.dock_error_m * 100:.1f} cm and "
                f"{m.dock_heading_error_deg:.1f}° off the table's docking pose" + passed
                + f"; robot contacts: {m.robot_arena_contacts} arena, {m.robot_table_contacts} table")

    def write_files(self, params: FetchParams, out_dir: Path, outcome: Outcome[Any, FetchMetrics]) -> list[str]:
        state = outcome.state
        assert isinstance(state, FetchState)
        planned = state.planned
        # the plan on its C-space and the drive; the planning lab's Task A figure (the map's two dilations) is
        # the plan scenarios' (0.3-0.5 s of a fetch's run)
        files = plots.plot_plan(state.plan_params, planned.original, planned.plan, out_dir,
                                params.drive.safety_margin_m, cspace_figure=False)
        if outcome.log:
            write_path_csv(out_dir / "path.csv", planned.plan.path)
            files.append("path.csv")
            files += plots.plot_drive(planned.original, planned.plan.path, outcome.log["pos/base/center"][:, :2],
                                      out_dir)
        return files


def probes(p: FetchParams) -> manipulation.Probes:
    """What the manipulation metrics watch: the goal's object, the table, the floor, the pads."""
    return manipulation.Probes(object=p.goal.object, support=table.SUPPORT_GEOM, floor=table.FLOOR_GEOM,
                               grippers={side: pad_geoms(side) for side in ARMS})


def arm_reference(plan: PassPlan, side: str) -> Any:
    """An arm's reference for a user's controller in its place: the tuck, then the solved pass."""
    sequence = ArmSequence(side, Timeline(), plan.q_tuck[plan.idx[side]].copy())

    def reference(t: float) -> JointReference:
        sequence.timeline = plan.timelines[side] if plan.timelines is not None else Timeline()
        return JointReference(*sequence.reference(t))

    return reference


def gripper_reference(plan: PassPlan, side: str) -> Any:
    """A gripper's reference for a user's controller in its place: open, then the solved pass's commands."""
    sequence = GripperSequence(Timeline())

    def reference(t: float) -> GripperReference:
        sequence.timeline = plan.timelines[side] if plan.timelines is not None else Timeline()
        return GripperReference(sequence.target(t))

    return reference
