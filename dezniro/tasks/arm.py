"""The model lab's 3-link arm: reach Cartesian targets through IK, a minimum-jerk joint reference and PID.

Used by ``arm-pid``, ``arm-payload``, ``arm-payload-tuned`` and ``arm-payload-feedforward``.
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
from dezniro.control.joint_trajectory import Feedforward, JointTrajectoryController
from dezniro.control.pid import MAX_KD, MAX_KI, MAX_KP, PidGains
from dezniro.control.plugin import Handout, sampled
from dezniro.control.trajectory import Segment, piecewise_reference
from dezniro.errors import ModelError, ScenarioError, UnreachablePose
from dezniro.kinematics.arm3 import Arm3
from dezniro.metrics.record import MetricsRecord, family
from dezniro.metrics.step_response import measure as measure_step
from dezniro.names import resolve
from dezniro.scenario import Scenario, load
from dezniro.scenes.asset import ModelConfig, build_spec
from dezniro.sim.episode import Episode
from dezniro.sim.observers import TrajectoryLogger
from dezniro.sim.video import Marker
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

ARM = Arm3()
JOINTS = ("q0", "q1", "q2")
EE_SITE = "ee"
HOME_KEY = "home"
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class ControllerConfig:
    """Joint PID gains, one per joint (q0, q1, q2), and the feedforward term."""

    kp: Vec3 = field(metadata={"min": 0.0, "max": MAX_KP, "unit": "N·m/rad"})
    kd: Vec3 = field(metadata={"min": 0.0, "max": MAX_KD, "unit": "N·m·s/rad"})
    ki: Vec3 = field(default=(0.0, 0.0, 0.0), metadata={"min": 0.0, "max": MAX_KI, "unit": "N·m/(rad·s)"})
    integral_limit_rad_s: Vec3 = field(default=(0.5, 0.5, 0.5), metadata={"min": 0.0, "max": 100.0, "unit": "rad·s"})
    feedforward: Feedforward = "none"

    def gains(self) -> PidGains:
        """The gains as the PID takes them."""
        return PidGains(kp=self.kp, ki=self.ki, kd=self.kd, integral_limit=self.integral_limit_rad_s)


@dataclass(frozen=True)
class TargetsConfig:
    """Cartesian targets [m], each reached by a move of ``move_s`` and held for ``hold_s``.

    The error at a target is measured over the last ``settle_window_s`` of its hold. ``ik_solution`` picks
    among the IK solutions: ``nearest`` (least joint motion from the previous goal), ``elbow-up`` or
    ``elbow-down`` (then the nearest of those).
    """

    xyz_m: tuple[Vec3, ...] = field(metadata={"min_len": 1, "min": -10.0, "max": 10.0, "unit": "m"})
    move_s: float = field(metadata={"min": 0.0, "max": 3600.0, "unit": "s"})
    hold_s: float = field(metadata={"gt": 0.0, "max": 3600.0, "unit": "s"})
    settle_window_s: float = field(default=0.5, metadata={"gt": 0.0, "max": 3600.0, "unit": "s"})
    ik_solution: Literal["nearest", "elbow-up", "elbow-down"] = "nearest"

    def check(self) -> tuple[str, str] | None:
        """The settle window must fit in a hold."""
        if self.settle_window_s > self.hold_s:
            return "settle_window_s", f"expected at most hold_s = {self.hold_s:g} s, got {self.settle_window_s:g}"
        return None


@dataclass(frozen=True)
class CompareConfig:
    """Another arm scenario to run on the same targets, so the metrics compare the two controllers."""

    scenario: str = ""


@dataclass(frozen=True, kw_only=True)
class ArmTargetsParams(SimulationParams):
    """The arm task's keys: the model (scene file and edits such as the payload), gains and targets."""

    model: ModelConfig
    controller: ControllerConfig
    targets: TargetsConfig
    compare: CompareConfig = CompareConfig()


def choose_solution(
    solutions: list[NDArray[np.float64]], previous: NDArray[np.float64], rule: str
) -> NDArray[np.float64]:
    """Pick one IK solution and unwrap it next to ``previous`` so the joints take the short way round."""
    unwrapped = [previous + np.remainder(s - previous + math.pi, 2 * math.pi) - math.pi for s in solutions]
    if rule != "nearest":
        elbow_z = [ARM.l1 * math.sin(s[1]) for s in unwrapped]
        best = max(elbow_z) if rule == "elbow-up" else min(elbow_z)
        unwrapped = [s for s, z in zip(unwrapped, elbow_z) if abs(z - best) < 1e-9]
    return min(unwrapped, key=lambda s: float(np.sum((s - previous) ** 2)))


def joint_goals(targets: TargetsConfig, q_home: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    """The joint goal of every target, each chosen relative to the previous one."""
    goals = []
    previous = q_home
    for xyz in targets.xyz_m:
        previous = choose_solution(ARM.ik(xyz, q0_on_axis=float(previous[0])), previous, targets.ik_solution)
        goals.append(previous)
    return goals


def schedule_s(targets: TargetsConfig) -> float:
    """Time to move to and hold every target [s]."""
    return len(targets.xyz_m) * (targets.move_s + targets.hold_s)


GROUPS = {"arm": JOINTS}  # the 3-link arm's one actuator group: a torque motor per joint


def load_compared(scenario: Scenario[ArmTargetsParams]) -> Scenario[ArmTargetsParams]:
    """The scenario named by ``compare.scenario``, at this one's duration (its own comparison switched off)."""
    p = scenario.params
    try:
        other = load(p.compare.scenario, ["compare.scenario=''"], {ArmTargetsTask.name: ArmTargetsTask()})
    except ScenarioError as err:
        raise ScenarioError(f"{scenario.source}: key 'compare.scenario': {err}") from err
    if other.params.targets.xyz_m != p.targets.xyz_m:
        raise ScenarioError(f"{scenario.source}: key 'compare.scenario': '{p.compare.scenario}' must have the same "
                            "targets")
    return other.with_params(dataclasses.replace(other.params, duration_s=p.duration_s))


@dataclass(frozen=True)
class TargetMetrics(MetricsRecord):
    """One target's measures: the worst end-effector error over its settle window [m] and each motor's mean
    torque holding it [N·m] (None: the window was not reached)."""

    error_m: float | None
    hold_torque_Nm: Mapping[str, float | None] = family("hold_torque_{}_Nm")


@dataclass(frozen=True)
class JointStepMetrics(MetricsRecord):
    """One joint's step response (dezniro.metrics.step_response)."""

    itae_rad_s2: float
    overshoot_pct: float | None
    rise_time_s: float | None
    settling_time_s: float | None
    settled: bool


@dataclass(frozen=True)
class StepMetrics(MetricsRecord):
    """A step run's measures: every joint's, and the totals a tuner optimises (ITAE summed over the joints,
    the largest overshoot, the longest settling time: None if a joint never settles)."""

    step_itae_rad_s2: float
    step_overshoot_max_pct: float | None
    step_settled: bool
    step_settling_time_max_s: float | None
    joints: Mapping[str, JointStepMetrics] = family("step_{}_")


@dataclass(frozen=True)
class BaselineMetrics(MetricsRecord):
    """Against the ``compare.scenario`` run on the same targets: its errors, ours over its, and the largest of
    our gains over its."""

    baseline_rms_tracking_error_m: float
    baseline_max_target_error_m: float | None
    tracking_error_ratio: float
    max_gain_ratio: float
    baseline_held_joint_error_rad: Mapping[str, float | None] = family("baseline_held_joint_error_{}_rad")


@dataclass(frozen=True)
class ArmMetrics(MetricsRecord):
    """The arm task's metrics."""

    max_target_error_m: float | None
    rms_tracking_error_m: float
    saturation_fraction: float
    max_contacts: int
    duration_s: float
    max_joint_error_ratio_q1_q2: float | None  # the shoulder's largest joint error over the elbow's
    targets: Mapping[str, TargetMetrics] = family("target_{}_")
    max_joint_error_rad: Mapping[str, float] = family("max_joint_error_{}_rad")  # |q_ref − q| over the run
    held_joint_error_rad: Mapping[str, float | None] = family("held_joint_error_{}_rad")  # over the holds
    peak_torque_Nm: Mapping[str, float] = family("peak_torque_{}_Nm")
    final_error_rad: Mapping[str, float] = family("final_error_{}_rad")
    step: StepMetrics | None = None
    baseline: BaselineMetrics | None = None


@dataclass(frozen=True)
class ArmState:
    """What the measurement needs of the build: the joint reference (positions, velocities) per tick, each
    motor's torque limit [N·m], and the compared scenario's Kp and Kd (empty without one)."""

    q_ref: NDArray[np.float64]
    qd_ref: NDArray[np.float64]
    torque_limits: NDArray[np.float64]
    baseline_gains: tuple[float, ...] = ()


def is_step(targets: TargetsConfig) -> bool:
    """One target reached with no move time: the joint reference steps at t = 0, and the classic step
    measures apply (the gain table's rows are such runs)."""
    return len(targets.xyz_m) == 1 and targets.move_s == 0.0


def step_metrics(time: NDArray[np.float64], qpos: NDArray[np.float64], q_goal: NDArray[np.float64]) -> StepMetrics:
    """Each joint's step response and the totals."""
    responses = [measure_step(time, qpos[:, j], float(q_goal[j])) for j in range(len(JOINTS))]
    overshoots = [r.overshoot_pct for r in responses if r.overshoot_pct is not None]
    settled = all(r.settled for r in responses)
    times = [r.settling_time_s for r in responses]
    return StepMetrics(
        step_itae_rad_s2=float(sum(r.itae_rad_s2 for r in responses)),
        step_overshoot_max_pct=float(max(overshoots)) if overshoots else None,
        step_settled=settled,
        step_settling_time_max_s=(float(max(t for t in times if t is not None))
                                  if settled and all(t is not None for t in times) else None),
        joints={joint: JointStepMetrics(r.itae_rad_s2, r.overshoot_pct, r.rise_time_s,
                                        r.settling_time_s if r.settled else None, r.settled)
                for joint, r in zip(JOINTS, responses)},
    )


class ArmTargetsTask(SimulatedTask[ArmTargetsParams, ArmState, ArmMetrics], name="arm-targets"):
    """``task = "arm-targets"``."""

    def validate(self, scenario: Scenario[ArmTargetsParams]) -> None:
        p = scenario.params
        src = scenario.source
        for i, xyz in enumerate(p.targets.xyz_m):
            try:
                ARM.ik(xyz)
            except UnreachablePose as err:
                raise UnreachablePose(f"{src}: key 'targets.xyz_m[{i}]': {err}") from err
        need = schedule_s(p.targets)
        if p.duration_s + 1e-9 < need:
            raise ScenarioError(
                f"{src}: key 'duration_s': expected at least {need:g} s (every target's move and hold), "
                f"got {p.duration_s:g}"
            )
        # Last, once the file itself is valid: the model builds, has the arm, and its step fits the period.
        self._model(scenario)
        if p.compare.scenario:
            load_compared(scenario)

    def _model(self, scenario: Scenario[ArmTargetsParams]) -> tuple[mujoco.MjSpec, mujoco.MjModel, int]:
        """The scenario's model (its spec, compiled) and the id of its ``home`` keyframe."""
        p = scenario.params
        try:
            spec = build_spec(p.model)
        except ModelError as err:
            raise ModelError(f"{scenario.source}: {err}") from err
        model = compile_checked(spec, scenario, p.control_dt_s)
        try:
            for joint in JOINTS:
                resolve(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
            home = resolve(model, mujoco.mjtObj.mjOBJ_KEY, HOME_KEY)
        except ModelError as err:
            raise ModelError(f"{scenario.source}: key 'model.scene': {err} (the arm task needs the 3-link arm)")
        return spec, model, home

    def build(self, scenario: Scenario[ArmTargetsParams]) -> Built[ArmState]:
        """The model, the reference through IK and minimum-jerk moves, and the PID (nothing runs here)."""
        p = scenario.params
        spec, model, home = self._model(scenario)
        q_home = model.key_qpos[home].copy()
        goals = joint_goals(p.targets, q_home)
        segments = [Segment(g, p.targets.move_s, p.targets.hold_s) for g in goals]
        n_ticks = round(p.duration_s / p.control_dt_s)
        t = np.arange(n_ticks + 1, dtype=np.float64) * p.control_dt_s
        q_ref, qd_ref, qdd_ref = piecewise_reference(q_home, segments, t)
        controller = JointTrajectoryController(
            q_ref, qd_ref, qdd_ref, p.controller.gains(), p.control_dt_s, p.controller.feedforward
        )
        period = p.targets.move_s + p.targets.hold_s
        targets = np.array(p.targets.xyz_m)

        def markers(time_s: float) -> list[Marker]:
            i = min(int(time_s // period), len(targets) - 1)
            return [Marker(pos=tuple(targets[i]))]

        def initial_state(model: mujoco.MjModel, data: mujoco.MjData, seed: int) -> None:
            mujoco.mj_resetDataKeyframe(model, data, home)

        logger = TrajectoryLogger(sites=(EE_SITE,))
        episode = Episode(model, mujoco.MjData(model), p.duration_s, p.control_dt_s, initial_state, [logger],
                          groups=GROUPS)
        baselines = (load_compared(scenario),) if p.compare.scenario else ()
        theirs = baselines[0].params.controller if baselines else None
        state = ArmState(q_ref, qd_ref, np.abs(model.actuator_ctrlrange).min(axis=1),
                         theirs.kp + theirs.kd if theirs is not None else ())
        handout = Handout(reference=sampled(q_ref, qd_ref, qdd_ref, p.control_dt_s), settings=p.controller)
        return Built(spec, episode, {"arm": controller}, logger, state, markers, baselines, {"arm": handout})

    def measure(self, params: ArmTargetsParams, state: ArmState, log: Arrays,
                baselines: Sequence[RowRun] = ()) -> Measured[ArmMetrics]:
        """The arm metrics from the log; the reference arrays for the plots."""
        p = params
        time = log["time"]
        ee = log["pos/ee"]
        n = len(time)
        q_ref = state.q_ref[:n]
        ee_ref = ARM.fk_many(q_ref)
        period = p.targets.move_s + p.targets.hold_s
        target_idx = np.minimum((time // period).astype(int), len(p.targets.xyz_m) - 1)
        target_xyz = np.array(p.targets.xyz_m)[target_idx]
        err = np.linalg.norm(ee - target_xyz, axis=1)
        ctrl = log["ctrl"]
        targets: dict[str, TargetMetrics] = {}
        joint_err = np.abs(q_ref - log["qpos"])
        held = np.zeros(n, dtype=bool)  # every target's settle window
        for i in range(len(p.targets.xyz_m)):
            end = (i + 1) * period
            window = (time >= end - p.targets.settle_window_s - 1e-9) & (time <= end + 1e-9) & (target_idx == i)
            held |= window
            # The torque each motor gives to hold the target: its mean over the settle window.
            targets[str(i + 1)] = TargetMetrics(
                float(err[window].max()) if window.any() else None,
                {joint: float(ctrl[window, j].mean()) if window.any() else None for j, joint in enumerate(JOINTS)})
        measured = [t.error_m for t in targets.values() if t.error_m is not None]
        rms = float(np.sqrt(np.mean(np.sum((ee - ee_ref) ** 2, axis=1))))
        worst = float(max(measured)) if len(measured) == len(p.targets.xyz_m) else None
        baseline = None
        references = {"target/q_ref": q_ref, "target/qd_ref": state.qd_ref[:n], "target/xyz": target_xyz,
                      "target/ee_ref": ee_ref}
        if baselines:
            base = baselines[0]
            assert base.measured is not None, "the baseline's simulation diverged"
            b = base.measured.metrics
            ours = p.controller
            ratios = [x / y for x, y in zip(ours.kp + ours.kd, state.baseline_gains) if y > 0]
            baseline = BaselineMetrics(b.rms_tracking_error_m, b.max_target_error_m, rms / b.rms_tracking_error_m,
                                       float(max(ratios)), dict(b.held_joint_error_rad))
            references["baseline/pos/ee"] = base.log["pos/ee"]
        metrics = ArmMetrics(
            max_target_error_m=worst,
            rms_tracking_error_m=rms,
            saturation_fraction=float(np.mean(np.any(np.abs(ctrl) >= state.torque_limits - 1e-9, axis=1))),
            max_contacts=int(log["ncon"].max()),
            duration_s=round(float(time[-1]), 9),
            max_joint_error_ratio_q1_q2=(float(joint_err[:, 1].max() / joint_err[:, 2].max())
                                         if joint_err[:, 2].max() > 0 else None),
            targets=targets,
            max_joint_error_rad={joint: float(joint_err[:, j].max()) for j, joint in enumerate(JOINTS)},
            held_joint_error_rad={joint: float(joint_err[held, j].max()) if held.any() else None
                                  for j, joint in enumerate(JOINTS)},
            peak_torque_Nm={joint: float(np.abs(ctrl[:, j]).max()) for j, joint in enumerate(JOINTS)},
            final_error_rad={joint: float(q_ref[-1, j] - log["qpos"][-1, j]) for j, joint in enumerate(JOINTS)},
            step=step_metrics(time, log["qpos"], q_ref[-1]) if is_step(p.targets) else None,
            baseline=baseline,
        )
        return Measured(metrics, references)

    def summary(self, params: ArmTargetsParams, metrics: ArmMetrics) -> str:
        m = metrics
        if m.step is not None:
            st = m.step
            return (f"step: ITAE {st.step_itae_rad_s2:.3f} rad·s² over the joints, overshoot at most "
                    f"{st.step_overshoot_max_pct or 0.0:.2f} %, "
                    + (f"every joint settled by {st.step_settling_time_max_s:.2f} s"
                       if st.step_settling_time_max_s is not None else "a joint never settles within 2 %")
                    + f", {100 * m.saturation_fraction:.2f} % of ticks at a torque limit")
        worst = m.max_target_error_m
        text = (f"worst held error {worst * 100:.2f} cm over {len(params.targets.xyz_m)} targets"
                if worst is not None else "a target was not measured")
        text += f", RMS tracking error {m.rms_tracking_error_m * 1000:.1f} mm"
        if m.baseline is not None:
            text += f" ({m.baseline.tracking_error_ratio:.3f} x {params.compare.scenario})"
        return text

    def write_files(self, params: ArmTargetsParams, out_dir: Path, outcome: Outcome[Any, ArmMetrics]) -> list[str]:
        return plots.plot_arm_run({**outcome.log, **outcome.measured.references}, JOINTS, out_dir)
