"""The model lab's 3-link arm: reach Cartesian targets through IK, a minimum-jerk joint reference and PID.

Used by ``arm-pid``, ``arm-payload``, ``arm-payload-tuned`` and ``arm-payload-feedforward``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro import plots
from dezniro.control.joint_trajectory import Feedforward, JointTrajectoryController
from dezniro.control.pid import MAX_KD, MAX_KI, MAX_KP, PidGains
from dezniro.control.trajectory import Segment, piecewise_reference
from dezniro.errors import ModelError, ScenarioError, UnreachablePose
from dezniro.kinematics.arm3 import Arm3
from dezniro.metrics.step_response import measure as measure_step
from dezniro.names import resolve
from dezniro.scenario import Scenario, load
from dezniro.scenes.asset import ModelConfig, build_spec
from dezniro.sim.episode import Episode
from dezniro.sim.observers import TrajectoryLogger
from dezniro.sim.video import Marker
from dezniro.tasks.base import (
    HEADLESS,
    Arrays,
    Metrics,
    RunContext,
    Setup,
    SimulationParams,
    TaskResult,
    compile_checked,
    simulate,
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


STEP_MEASURES = ("itae_rad_s2", "overshoot_pct", "rise_time_s", "settling_time_s", "settled")


def is_step(targets: TargetsConfig) -> bool:
    """One target reached with no move time: the joint reference steps at t = 0, and the classic step
    measures apply (the gain table's rows are such runs)."""
    return len(targets.xyz_m) == 1 and targets.move_s == 0.0


def step_metrics(time: NDArray[np.float64], qpos: NDArray[np.float64], q_goal: NDArray[np.float64]) -> Metrics:
    """Each joint's step response (dezniro.metrics.step_response) and the totals a tuner optimises: ITAE
    summed over the joints, the largest overshoot, the longest settling time (None if a joint never settles)."""
    out: Metrics = {}
    responses = [measure_step(time, qpos[:, j], float(q_goal[j])) for j in range(len(JOINTS))]
    for joint, r in zip(JOINTS, responses):
        out[f"step_{joint}_itae_rad_s2"] = r.itae_rad_s2
        out[f"step_{joint}_overshoot_pct"] = r.overshoot_pct
        out[f"step_{joint}_rise_time_s"] = r.rise_time_s
        out[f"step_{joint}_settling_time_s"] = r.settling_time_s if r.settled else None
        out[f"step_{joint}_settled"] = r.settled
    out["step_itae_rad_s2"] = float(sum(r.itae_rad_s2 for r in responses))
    overshoots = [r.overshoot_pct for r in responses if r.overshoot_pct is not None]
    out["step_overshoot_max_pct"] = float(max(overshoots)) if overshoots else None
    out["step_settled"] = all(r.settled for r in responses)
    times = [r.settling_time_s for r in responses]
    out["step_settling_time_max_s"] = (float(max(t for t in times if t is not None))
                                       if out["step_settled"] and all(t is not None for t in times) else None)
    return out


class ArmTargetsTask:
    """``task = "arm-targets"``."""

    name: ClassVar[str] = "arm-targets"
    Params: ClassVar[type] = ArmTargetsParams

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
        # Last, once the file itself is valid: the model builds and its timestep fits the control period.
        self.setup(scenario)
        if p.compare.scenario:
            load_compared(scenario)

    def metric_names(self, scenario: Scenario[ArmTargetsParams]) -> set[str]:
        p = scenario.params
        out = {
            "max_target_error_m",
            "rms_tracking_error_m",
            "saturation_fraction",
            "max_contacts",
            "duration_s",
        }
        out |= {f"target_{i + 1}_error_m" for i in range(len(p.targets.xyz_m))}
        out |= {f"target_{i + 1}_hold_torque_{j}_Nm" for i in range(len(p.targets.xyz_m)) for j in JOINTS}
        out |= {f"peak_torque_{j}_Nm" for j in JOINTS}
        out |= {f"final_error_{j}_rad" for j in JOINTS}
        if is_step(p.targets):
            out |= {f"step_{j}_{m}" for j in JOINTS for m in STEP_MEASURES}
            out |= {"step_itae_rad_s2", "step_overshoot_max_pct", "step_settling_time_max_s", "step_settled"}
        if p.compare.scenario:
            out |= {
                "baseline_rms_tracking_error_m",
                "baseline_max_target_error_m",
                "tracking_error_ratio",
                "max_gain_ratio",
            }
        return out

    def setup(self, scenario: Scenario[ArmTargetsParams]) -> Setup:
        """The model, the reference through IK and minimum-jerk moves, and the PID (nothing runs here)."""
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
        return Setup(spec, episode, controller, logger, markers,
                     extra={"q_ref": q_ref, "qd_ref": qd_ref, "qdd_ref": qdd_ref})

    def measure(self, scenario: Scenario[ArmTargetsParams], setup: Setup, arrays: Arrays) -> Metrics:
        """The arm metrics from the log (and the reference arrays added to it)."""
        p = scenario.params
        time = arrays["time"]
        ee = arrays["pos/ee"]
        n = len(time)
        q_ref = setup.extra["q_ref"][:n]
        ee_ref = ARM.fk_many(q_ref)
        period = p.targets.move_s + p.targets.hold_s
        target_idx = np.minimum((time // period).astype(int), len(p.targets.xyz_m) - 1)
        target_xyz = np.array(p.targets.xyz_m)[target_idx]
        err = np.linalg.norm(ee - target_xyz, axis=1)
        metrics: Metrics = {}
        for i in range(len(p.targets.xyz_m)):
            end = (i + 1) * period
            window = (time >= end - p.targets.settle_window_s - 1e-9) & (time <= end + 1e-9) & (target_idx == i)
            metrics[f"target_{i + 1}_error_m"] = float(err[window].max()) if window.any() else None
            # The torque each motor gives to hold the target: its mean over the settle window.
            for j, joint in enumerate(JOINTS):
                metrics[f"target_{i + 1}_hold_torque_{joint}_Nm"] = (
                    float(arrays["ctrl"][window, j].mean()) if window.any() else None)
        measured = [v for k, v in metrics.items() if k.endswith("_error_m") and v is not None]
        metrics["max_target_error_m"] = (
            float(max(measured)) if len(measured) == len(p.targets.xyz_m) else None  # type: ignore[type-var]
        )
        metrics["rms_tracking_error_m"] = float(np.sqrt(np.mean(np.sum((ee - ee_ref) ** 2, axis=1))))
        limits = np.abs(setup.episode.model.actuator_ctrlrange).min(axis=1)
        ctrl = arrays["ctrl"]
        for j, joint in enumerate(JOINTS):
            metrics[f"peak_torque_{joint}_Nm"] = float(np.abs(ctrl[:, j]).max())
            metrics[f"final_error_{joint}_rad"] = float(q_ref[-1, j] - arrays["qpos"][-1, j])
        metrics["saturation_fraction"] = float(np.mean(np.any(np.abs(ctrl) >= limits - 1e-9, axis=1)))
        if is_step(p.targets):
            metrics.update(step_metrics(time, arrays["qpos"], q_ref[-1]))
        metrics["max_contacts"] = int(arrays["ncon"].max())
        metrics["duration_s"] = round(float(time[-1]), 9)
        arrays["target/q_ref"] = q_ref
        arrays["target/qd_ref"] = setup.extra["qd_ref"][:n]
        arrays["target/xyz"] = target_xyz
        arrays["target/ee_ref"] = ee_ref
        return metrics

    def run(self, scenario: Scenario[ArmTargetsParams], ctx: RunContext) -> TaskResult:
        p = scenario.params
        setup = self.setup(scenario)
        arrays = simulate(setup, scenario, ctx)
        m = self.measure(scenario, setup, arrays)
        result = TaskResult(metrics=m, arrays=arrays, spec=setup.spec, sim_time_s=p.duration_s)
        if p.compare.scenario:
            base = load_compared(scenario)
            base_setup = self.setup(base)
            base_arrays = simulate(base_setup, base, HEADLESS)
            b = self.measure(base, base_setup, base_arrays)
            m["baseline_rms_tracking_error_m"] = b["rms_tracking_error_m"]
            m["baseline_max_target_error_m"] = b["max_target_error_m"]
            m["tracking_error_ratio"] = float(m["rms_tracking_error_m"]) / float(b["rms_tracking_error_m"])  # type: ignore[arg-type]
            ours, theirs = p.controller, base.params.controller
            ratios = [a / b_ for a, b_ in zip(ours.kp + ours.kd, theirs.kp + theirs.kd) if b_ > 0]
            m["max_gain_ratio"] = float(max(ratios))
            arrays["baseline/pos/ee"] = base_arrays["pos/ee"]
            result.sim_time_s += base.params.duration_s
        if ctx.out_dir is not None:
            result.files += plots.plot_arm_run(arrays, JOINTS, ctx.out_dir)
        worst = m["max_target_error_m"]
        result.summary = (
            f"worst held error {float(worst) * 100:.2f} cm over {len(p.targets.xyz_m)} targets"  # type: ignore[arg-type]
            if worst is not None else "a target was not measured"
        ) + f", RMS tracking error {float(m['rms_tracking_error_m']) * 1000:.1f} mm"  # type: ignore[arg-type]
        if "tracking_error_ratio" in m:
            result.summary += f" ({float(m['tracking_error_ratio']):.3f} x {p.compare.scenario})"  # type: ignore[arg-type]
        if is_step(p.targets):
            settle = m["step_settling_time_max_s"]
            result.summary = (f"step: ITAE {float(m['step_itae_rad_s2']):.3f} rad·s² over the joints, overshoot at "  # type: ignore[arg-type]
                              f"most {float(m['step_overshoot_max_pct'] or 0.0):.2f} %, "  # type: ignore[arg-type]
                              + (f"every joint settled by {float(settle):.2f} s" if settle is not None  # type: ignore[arg-type]
                                 else "a joint never settles within 2 %")
                              + f", {100 * float(m['saturation_fraction']):.2f} % of ticks at a torque limit")  # type: ignore[arg-type]
        return result
