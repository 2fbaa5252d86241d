"""The interaction lab's velocity control (tasks C–G, ``task = "velocity"``): one arm through its joint
velocity servos, the other holding.

The hand follows a Cartesian reference (``dezniro.control.cartesian``): ``pick`` reaches the approach pose
``approach_m`` above the target, descends slowly, closes the gripper, rises; ``circle`` moves to the circle
and goes round it at constant orientation; ``hold`` keeps the hand where it starts, the arm starting in the
IK solution of the pose (for the null-space tasks). The controller is the lab's twist + damped
pseudoinverse (``pinv``, with a posture or elbow task in the null space) or mink's differential IK
(``mink``). Every metric is measured from the logged state.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro import plots
from dezniro.control.cartesian import PoseTrajectory
from dezniro.control.plugin import GripperReference, Handout, HandPose
from dezniro.control.sequence import FINGER_CLOSED_M, FINGER_OPEN_M, GripperSequence, Timeline
from dezniro.control.velocity import (
    CommandStream,
    ElbowAway,
    JointReference,
    MinkVelocity,
    Posture,
    StopAt,
    TwistPinv,
)
from dezniro.errors import ScenarioError
from dezniro.kinematics import quaternions
from dezniro.kinematics.euler import rotation_from_rpy
from dezniro.kinematics.ik import ArmIk
from dezniro.metrics import manipulation
from dezniro.metrics.record import MetricsRecord
from dezniro.robots.denir import ARM_JOINTS, DenirConfig, arm_only_model, arm_qpos, joint_qpos_indices, pad_geoms
from dezniro.scenario import Scenario
from dezniro.scenes import table
from dezniro.scenes.objects import BrickConfig, FreeStarts, ObjectsConfig, SphereConfig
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

Vec3 = tuple[float, float, float]
REST_RAD_S = 0.01  # every joint slower than this: the arm is at rest
POSTURE_OFFSET_RAD = (0.5, 0.0, -0.6, 0.0, 0.0, 0.0, 0.0)  # where IK starts looking for the other solution


@dataclass(frozen=True)
class ReferenceConfig:
    """The hand's reference. ``xyz_m`` is the grasp point (``pick``), the circle's centre (``circle``) or the
    held pose (``hold``); ``rpy`` = (roll, pitch, yaw) [rad], the lab's order, R = Rz(yaw) Ry(pitch) Rx(roll)."""

    kind: Literal["pick", "circle", "hold"]
    xyz_m: Vec3 = field(metadata={"min": -2.0, "max": 3.0, "unit": "m"})
    rpy: Vec3 = field(metadata={"min": -7.0, "max": 7.0, "unit": "rad"})
    approach_m: float = field(default=0.18, metadata={"min": 0.0, "max": 0.5, "unit": "m"})
    move_s: float = field(default=3.0, metadata={"gt": 0.0, "max": 60.0, "unit": "s"})
    descend_s: float = field(default=3.0, metadata={"gt": 0.0, "max": 60.0, "unit": "s"})
    grasp_s: float = field(default=1.0, metadata={"gt": 0.0, "max": 60.0, "unit": "s"})
    rise_s: float = field(default=3.0, metadata={"gt": 0.0, "max": 60.0, "unit": "s"})
    radius_m: float = field(default=0.05, metadata={"gt": 0.0, "max": 0.5, "unit": "m"})
    turns: float = field(default=1.0, metadata={"gt": 0.0, "max": 20.0, "unit": "turns"})
    circle_s: float = field(default=8.0, metadata={"gt": 0.0, "max": 600.0, "unit": "s"})


@dataclass(frozen=True)
class VelocityControllerConfig:
    """The controller. ``epsilon`` is the hand's damping (the lab: 1e-10), ``twist_dt_s`` the lab's Δt.
    ``secondary``: ``posture`` (towards another IK solution of the held pose) or ``elbow`` (away from the
    sphere ``obstacle``); ``project`` = false adds q̇₂ without the null-space projector. ``stop_commands_s``
    > 0 stops the command stream then (the lab's Ctrl-C); ``watchdog`` then zeroes the velocities once a
    command is ``watchdog_periods`` control periods late. ``kind = "position"``: the same twist law integrated
    on the kinematic model before the run, its joint angles sent to position servos (position control of the
    same motion)."""

    kind: Literal["pinv", "mink", "position"] = "pinv"
    epsilon: float = field(default=1e-10, metadata={"gt": 0.0, "max": 1.0, "unit": "m²"})
    twist_dt_s: float = field(default=0.01, metadata={"gt": 0.0, "max": 1.0, "unit": "s"})
    secondary: Literal["none", "posture", "elbow"] = "none"
    project: bool = True
    posture_gain: float = field(default=0.01, metadata={"gt": 0.0, "max": 1.0, "unit": "1 (of the error per tick)"})
    obstacle: str = ""
    elbow_epsilon: float = field(default=1e-6, metadata={"gt": 0.0, "max": 1.0, "unit": "m²"})
    elbow_speed_m_s: float = field(default=0.05, metadata={"gt": 0.0, "max": 1.0, "unit": "m/s"})
    elbow_influence_m: float = field(default=0.3, metadata={"gt": 0.0, "max": 2.0, "unit": "m"})
    mink_damping: float = field(default=1e-6, metadata={"min": 0.0, "max": 1.0, "unit": "1"})
    stop_commands_s: float = field(default=0.0, metadata={"min": 0.0, "max": 3600.0, "unit": "s"})
    watchdog: bool = True
    watchdog_periods: int = field(default=2, metadata={"min": 1, "max": 1000})


@dataclass(frozen=True)
class SensorConfig:
    """How the controller measures the hand: ``position_noise_m``, a normal error of σ [m] on each axis of
    every position reading (0: exact, as MuJoCo knows it). It feeds the lab's law (``controller.kind =
    "pinv"``), whose twist is a finite difference of the measured position over ``twist_dt_s``."""

    position_noise_m: float = field(default=0.0, metadata={"min": 0.0, "max": 0.05, "unit": "m"})


@dataclass(frozen=True, kw_only=True)
class VelocityParams(SimulationParams):
    """The velocity task's keys: which arm, its reference and controller, and the objects."""

    arm: Literal["left", "right"] = "left"
    reference: ReferenceConfig
    controller: VelocityControllerConfig = VelocityControllerConfig()
    bricks: tuple[BrickConfig, ...] = ()
    spheres: tuple[SphereConfig, ...] = ()
    sensor: SensorConfig = SensorConfig()


def quat_of(rpy: Sequence[float]) -> np.ndarray:
    """(w, x, y, z) of the lab's rpy."""
    return quaternions.from_matrices(rotation_from_rpy(*rpy), canonical=False)[0]  # SciPy's, to the bit (a test)


def reference_of(r: ReferenceConfig, p0: np.ndarray, q0: np.ndarray) -> tuple[PoseTrajectory, float | None]:
    """The hand's trajectory from its start pose, and when the gripper closes (pick)."""
    target, q = np.asarray(r.xyz_m, dtype=float), quat_of(r.rpy)
    path = PoseTrajectory(p0, q0)
    if r.kind == "pick":
        above = target + np.array([0.0, 0.0, r.approach_m])
        path.move(above, q, r.move_s).move(target, q, r.descend_s)
        close_s = path.end_s
        path.wait(r.grasp_s).move(above, q, r.rise_s)
        return path, close_s
    if r.kind == "circle":
        path.move(target + np.array([r.radius_m, 0.0, 0.0]), q, r.move_s)
        path.circle(target, r.radius_m, r.turns, r.circle_s)
        return path, None
    return path, None


def build_world(p: VelocityParams) -> table.World:
    """The table with DE NIRO and the objects: the controlled arm on its velocity servos, the other holding on
    its position servos (Baxter runs each limb in its own mode). The velocity scenarios' files step it at 5 ms
    with MuJoCo's discrete integrator (``[physics]``): the servos' law is their damping kv (ctrl − q̇), which
    that integrator solves implicitly together with the contacts, with the results of the table's own 2 ms
    implicitfast step (a test compares every scenario's metrics); implicitfast at 5 ms lets the brick slip
    2 cm in the grasp."""
    return table.build(DenirConfig.one_arm(p.arm, "position" if p.controller.kind == "position" else "velocity"), ObjectsConfig(bricks=p.bricks, spheres=p.spheres))


@dataclass(frozen=True)
class PickMetrics(MetricsRecord):
    """A pick: lifts and drops of the brick, whether the hand holds it at the end, how high it rose [m]."""

    lifts: int
    drops: int
    held_at_end: bool
    brick_lift_m: float


@dataclass(frozen=True)
class CircleMetrics(MetricsRecord):
    """A circle: the hand's distance from the circle in the plane [m] and its orientation error on it."""

    radial_error_rms_m: float
    radial_error_max_m: float
    circle_orientation_error_max_deg: float


@dataclass(frozen=True)
class HoldMetrics(MetricsRecord):
    """A held pose: how far the hand moved [mm] and turned."""

    hand_moved_mm: float
    hand_turned_deg: float


@dataclass(frozen=True)
class PostureMetrics(MetricsRecord):
    """The posture task: the arm's distance from the other IK solution at the start and end [rad]."""

    posture_distance_start_rad: float
    posture_distance_end_rad: float
    posture_distance_reduction: float


@dataclass(frozen=True)
class ElbowMetrics(MetricsRecord):
    """The sphere beside the elbow: the elbow's clearance when it appears and at the end [m], and contacts."""

    elbow_clearance_start_m: float
    elbow_clearance_end_m: float
    elbow_clearance_gain_m: float
    sphere_contacts: int


@dataclass(frozen=True)
class StopMetrics(MetricsRecord):
    """After the command stream stops: how far the hand travelled [m] and how long until the arm rests [s]."""

    travel_after_stop_m: float
    rest_after_stop_s: float | None
    travel_until_rest_m: float | None


@dataclass(frozen=True)
class VelocityMetrics(MetricsRecord):
    """The velocity task's metrics: tracking, limits and contacts of every run, and the reference kind's and
    the controller's own."""

    position_error_rms_m: float
    position_error_max_m: float
    orientation_error_rms_deg: float
    orientation_error_max_deg: float
    tcp_speed_error_rms_m_s: float
    hand_velocity_noise_m_s: float  # RMS of the hand's velocity tick to tick (a forward difference) off the reference's
    clamped_ticks: int
    limit_ticks: int
    other_arm_drift_m: float
    arm_arm_contacts: int
    arm_table_contacts: int
    duration_s: float
    unreachable: bool = False
    pick: PickMetrics | None = None
    circle: CircleMetrics | None = None
    hold: HoldMetrics | None = None
    posture: PostureMetrics | None = None
    elbow: ElbowMetrics | None = None
    stop: StopMetrics | None = None


@dataclass(frozen=True)
class VelocityState:
    """What the measurement needs of the build: the hand's reference, the posture target (or None), the
    brick's probes (or None), the arm's qpos and dof addresses, its velocity actuators with their limits, and
    its joint ranges."""

    path: PoseTrajectory
    q_des: NDArray[np.float64] | None
    probes: manipulation.Probes | None
    qpos_idx: tuple[int, ...]
    dof_idx: tuple[int, ...]
    actuators: tuple[int, ...]
    rate_limits: NDArray[np.float64]
    joint_range: NDArray[np.float64]


class VelocityTask(SimulatedTask[VelocityParams, VelocityState, VelocityMetrics], name="velocity"):
    """``task = "velocity"``."""

    def validate(self, scenario: Scenario[VelocityParams]) -> None:
        p = scenario.params
        src = scenario.source
        c = p.controller
        if c.secondary == "elbow" and c.obstacle not in [s.name for s in p.spheres]:
            raise ScenarioError(f"{src}: key 'controller.obstacle': expected the name of a [[spheres]] entry, "
                                f"got {c.obstacle!r}; valid: {', '.join(s.name for s in p.spheres) or '(none)'}")
        if p.sensor.position_noise_m > 0 and c.kind == "mink":
            raise ScenarioError(f"{src}: key 'sensor.position_noise_m': expected 0 with controller.kind = \"mink\" "
                                "(the noisy position feeds the lab's twist, controller.kind = \"pinv\")")
        if c.secondary != "none" and c.kind != "pinv":
            raise ScenarioError(f"{src}: key 'controller.secondary': the null-space tasks are the pinv law's; "
                                f"{c.kind} follows the frame task alone")
        if p.sensor.position_noise_m > 0 and c.kind == "position":
            raise ScenarioError(f"{src}: key 'sensor.position_noise_m': expected 0 with controller.kind = "
                                "\"position\" (its joint reference is computed before the run)")
        if c.secondary == "posture" and p.reference.kind != "hold":
            raise ScenarioError(f"{src}: key 'controller.secondary': the posture task moves the arm while the hand "
                                "holds its pose: use reference.kind = 'hold'")
        if p.reference.kind == "pick" and not p.bricks:
            raise ScenarioError(f"{src}: key 'bricks': a pick needs a brick to pick")
        world = build_world(p)
        compile_checked(world.spec, scenario, p.control_dt_s)

    def build(self, scenario: Scenario[VelocityParams]) -> Built[VelocityState]:
        """The world (velocity servos), the start configuration, the reference, the controllers.

        Raises:
            UnreachablePose: a pose of the reference is out of the arm's reach (nothing has moved).
        """
        p = scenario.params
        c, r, side = p.controller, p.reference, p.arm
        other = "right" if side == "left" else "left"
        world = build_world(p)
        model = compile_checked(world.spec, scenario, p.control_dt_s)
        q_start = arm_qpos(model, model.qpos0)
        ik = ArmIk(model)
        idx = joint_qpos_indices(model, side)
        above = (r.xyz_m[0], r.xyz_m[1], r.xyz_m[2] + r.approach_m)
        goals = {"hold": [r.xyz_m], "circle": [r.xyz_m], "pick": [r.xyz_m, above]}
        for xyz in goals[r.kind]:
            solved = ik.solve(q_start, side, xyz, r.rpy)  # raises UnreachablePose with the residuals
            if r.kind == "hold":
                q_start = solved
        q_des = None
        if c.secondary == "posture":
            seed = q_start.copy()
            seed[idx] += np.asarray(POSTURE_OFFSET_RAD)
            q_des = ik.solve(seed, side, r.xyz_m, r.rpy)[idx]
        scratch = mujoco.MjData(model)
        scratch.qpos[:] = q_start
        mujoco.mj_kinematics(model, scratch)
        p0 = scratch.site(f"{side}/tcp").xpos.copy()
        quat0 = np.zeros(4)
        mujoco.mju_mat2Quat(quat0, scratch.site(f"{side}/tcp").xmat)
        path, close_s = reference_of(r, p0, quat0)
        if c.kind == "mink":
            inner: TwistPinv | MinkVelocity | JointReference = MinkVelocity(
                side, path, c.twist_dt_s, c.mink_damping, arm_only_model(world.spec, side))
        elif c.kind == "position":
            inner = JointReference(model, side, path, c.twist_dt_s, c.epsilon, q_start, p.control_dt_s,
                                   round(p.duration_s / p.control_dt_s))
        else:
            secondary = (Posture(q_des, c.posture_gain, c.twist_dt_s) if q_des is not None else
                         ElbowAway(c.obstacle, c.elbow_speed_m_s, c.elbow_influence_m, c.elbow_epsilon)
                         if c.secondary == "elbow" else None)
            inner = TwistPinv(side, path, c.twist_dt_s, c.epsilon, secondary, c.project,
                              p.sensor.position_noise_m, scenario.seed)
        watchdog_s = c.watchdog_periods * p.control_dt_s if c.watchdog else None
        gripper = Timeline(gripper=[(0.0, FINGER_OPEN_M)] + ([(close_s, FINGER_CLOSED_M)] if close_s else []))
        fingers = GripperSequence(gripper)
        if isinstance(inner, JointReference):  # position servos hold the last target on their own
            arm_controller: Controller = inner
        else:
            stream = StopAt(inner, c.stop_commands_s) if c.stop_commands_s > 0 else inner
            arm_controller = CommandStream(stream, watchdog_s)
        controllers: dict[str, Controller] = {f"{side}_arm": arm_controller, f"{side}_gripper": fingers}
        handouts = {f"{side}_arm": Handout(reference=lambda t: HandPose(*path.at(t)[:2]), settings=c, posture=q_des),
                    f"{side}_gripper": Handout(reference=lambda t: GripperReference(fingers.target(t)))}
        watch: dict[str, tuple[Sequence[int], Sequence[int]]] = dict(table.arm_contact_pairs(model))
        both_arms = watch["arm_table"][0]
        for sphere in p.spheres:
            watch["arm_sphere"] = (both_arms, [model.geom(sphere.name).id])
        probes = None
        if p.bricks:
            probes = manipulation.Probes(object=p.bricks[0].name, support=table.SUPPORT_GEOM, floor=table.FLOOR_GEOM,
                                         grippers={side: pad_geoms(side)})
            for key, (a, b) in probes.watch().items():
                watch[key] = ([model.geom(a).id], [model.geom(b).id])
        starts = FreeStarts.of(model, p.bricks)

        def initial_state(model: mujoco.MjModel, data: mujoco.MjData, seed: int) -> None:
            data.qpos[:] = q_start
            starts.apply(data, seed)

        sites = (f"{side}/tcp", f"{other}/tcp") + tuple(b.name for b in p.bricks)
        logger = TrajectoryLogger(sites=sites, bodies=(f"{side}/e1",) + tuple(s.name for s in p.spheres) +
                                  tuple(b.name for b in p.bricks), watch_contacts=watch)
        episode = Episode(model, mujoco.MjData(model), p.duration_s, p.control_dt_s, initial_state, [logger],
                          changes=world.changes, groups=world.groups)
        acts = tuple(model.actuator(a).id for a in world.groups[f"{side}_arm"])
        joints = [model.joint(f"{side}/{j}").id for j in ARM_JOINTS]
        # a velocity servo's control range is the joint's speed limit; a position servo's is no speed at all
        rates = (np.full(len(acts), np.inf) if c.kind == "position" else
                 np.abs(model.actuator_ctrlrange[list(acts)]).min(axis=1))
        state = VelocityState(path, q_des, probes, tuple(idx), tuple(int(model.jnt_dofadr[j]) for j in joints), acts,
                              rates, model.jnt_range[joints].copy())
        return Built(world.spec, episode, controllers, logger, state, handouts=handouts)

    def measure(self, params: VelocityParams, state: VelocityState, log: Arrays,
                baselines: Sequence[RowRun] = ()) -> Measured[VelocityMetrics]:
        """Tracking, limits, and the reference kind's own metrics, from the log."""
        p, arrays = params, log
        c, side = p.controller, p.arm
        other = "right" if side == "left" else "left"
        path = state.path
        t = arrays["time"]
        pos, quat = arrays[f"pos/{side}/tcp"], arrays[f"quat/{side}/tcp"]
        ref = [path.at(float(ti)) for ti in t]
        p_ref = np.array([x[0] for x in ref])
        q_ref = np.array([x[1] for x in ref])
        v_ref = np.array([x[2] for x in ref])
        err = np.linalg.norm(pos - p_ref, axis=1)
        ang = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(quat * q_ref, axis=1)), 0.0, 1.0)))
        speed = np.gradient(pos, t, axis=0)
        ctrl = arrays["ctrl"][:, list(state.actuators)]
        q = arrays["qpos"][:, list(state.qpos_idx)]
        lo, hi = state.joint_range.T
        other_tcp = arrays[f"pos/{other}/tcp"]
        r = p.reference
        pick = circle = hold = posture = elbow = stop = None
        if r.kind == "pick":
            probes = state.probes
            assert probes is not None
            man = manipulation.measure(arrays, probes, pos[-1, :2].tolist(), p.control_dt_s)
            held = manipulation.held(arrays, probes, side)
            z = arrays[f"pos/{probes.object}"][:, 2]
            pick = PickMetrics(man.lifts, man.drops, bool(held[-1]), float(z[-1] - z[0]))
        if r.kind == "circle":
            k = path.pieces.index(path.pieces[-1])
            on = np.array([path.phase(float(ti)) == k for ti in t])
            radial = np.abs(np.linalg.norm(pos[on, :2] - np.asarray(r.xyz_m[:2]), axis=1) - r.radius_m)
            circle = CircleMetrics(float(np.sqrt(np.mean(radial**2))), float(radial.max()), float(ang[on].max()))
        if r.kind == "hold":
            turned = 2 * np.arccos(np.clip(np.abs(quat @ quat[0]), 0.0, 1.0))
            hold = HoldMetrics(float(np.linalg.norm(pos - pos[0], axis=1).max() * 1e3),
                               float(np.degrees(turned).max()))
        if c.secondary == "posture":
            assert state.q_des is not None
            d0, d1 = float(np.linalg.norm(q[0] - state.q_des)), float(np.linalg.norm(q[-1] - state.q_des))
            posture = PostureMetrics(d0, d1, 1.0 - d1 / d0)
        if c.secondary == "elbow" or p.spheres:
            sphere = p.spheres[0]
            centre = arrays[f"pos/{sphere.name}"]
            clearance = np.linalg.norm(arrays[f"pos/{side}/e1"] - centre, axis=1) - sphere.radius_m
            present = np.abs(centre[:, 2] - sphere.pos_m[2]) < 1e-9
            first = int(np.flatnonzero(present)[0]) if present.any() else len(t) - 1
            elbow = ElbowMetrics(float(clearance[first]), float(clearance[-1]), float(clearance[-1] - clearance[first]),
                                 int(arrays["contacts/arm_sphere"].max()))
        if c.stop_commands_s > 0:
            k = int(np.searchsorted(t, c.stop_commands_s - 1e-9))
            travel = np.linalg.norm(pos[k:] - pos[k], axis=1)
            rest = np.flatnonzero(np.all(np.abs(arrays["qvel"][k:, list(state.dof_idx)]) < REST_RAD_S, axis=1))
            stop = StopMetrics(float(travel.max()), round(float(t[k + rest[0]] - t[k]), 9) if rest.size else None,
                               float(travel[: rest[0] + 1].max()) if rest.size else None)
        metrics = VelocityMetrics(
            position_error_rms_m=float(np.sqrt(np.mean(err**2))),
            position_error_max_m=float(err.max()),
            orientation_error_rms_deg=float(np.sqrt(np.mean(ang**2))),
            orientation_error_max_deg=float(ang.max()),
            tcp_speed_error_rms_m_s=float(np.sqrt(np.mean(np.sum((speed - v_ref) ** 2, axis=1)))),
            # tick to tick, the hand's displacement against the reference's over the same tick
            hand_velocity_noise_m_s=float(np.sqrt(np.mean(np.sum((np.diff(pos, axis=0) - np.diff(p_ref, axis=0))
                                                                 ** 2, axis=1))) / p.control_dt_s),
            clamped_ticks=int(np.count_nonzero(np.any(np.abs(ctrl) >= state.rate_limits - 1e-9, axis=1))),
            limit_ticks=int(np.count_nonzero(np.any((q >= hi - 0.01) | (q <= lo + 0.01), axis=1))),
            other_arm_drift_m=float(np.linalg.norm(other_tcp - other_tcp[0], axis=1).max()),
            arm_arm_contacts=int(arrays["contacts/arm_arm"].max()),
            arm_table_contacts=int(arrays["contacts/arm_table"].max()),
            duration_s=round(float(t[-1]), 9),
            pick=pick, circle=circle, hold=hold, posture=posture, elbow=elbow, stop=stop,
        )
        return Measured(metrics, {"target/tcp_pos": p_ref, "target/tcp_quat": q_ref})

    def summary(self, params: VelocityParams, metrics: VelocityMetrics) -> str:
        m = metrics
        return (f"hand tracks the reference within {m.position_error_max_m * 1000:.1f} mm "
                f"(RMS {m.position_error_rms_m * 1000:.2f} mm) and {m.orientation_error_max_deg:.2f}°; "
                f"{m.clamped_ticks} clamped ticks")

    def write_files(self, params: VelocityParams, out_dir: Path,
                    outcome: Outcome[Any, VelocityMetrics]) -> list[str]:
        return plots.plot_tracking({**outcome.log, **outcome.measured.references}, params.arm, out_dir)
