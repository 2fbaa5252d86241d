"""The planning lab's drive (``task = "drive"``): plan (on a C-space with a safety margin), then drive the
whole DE NIRO (wheeled base, torso, both arms rigid in Baxter's tuck) along the path in MuJoCo with pure
pursuit."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro import plots
from dezniro.control.plugin import Handout, PathReference
from dezniro.control.pure_pursuit import PurePursuit, PursuitParams
from dezniro.metrics import driving
from dezniro.metrics.record import MetricsRecord
from dezniro.names import resolve, subtree_geoms
from dezniro.plan.paths import clearance_along
from dezniro.robots.denir import BASE_ROOT
from dezniro.scenario import Scenario
from dezniro.scenes import arena
from dezniro.sim.episode import Episode
from dezniro.sim.observers import TrajectoryLogger
from dezniro.sim.video import Marker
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
from dezniro.tasks.plan import (
    PlanMetrics,
    Planned,
    PlanParams,
    finite_or_none,
    make_plan,
    plan_summary,
    validate_plan,
    write_path_csv,
)

# The depth [m] DE NIRO's wheels and casters settle into the floor's soft contacts at rest (measured: 0.1145 mm).
# The base starts there: started exactly touching, whether a wheel's contact exists in the first step hangs on
# rounding, and a difference of 1e-9 in the start pose spun the wheels up to 10 or 14 rad/s in the first tick.
REST_SINK_M = 1.145e-4


@dataclass(frozen=True)
class DriveConfig:
    """Path following in MuJoCo: pure pursuit gains, and the margin the plan keeps from obstacles."""

    lookahead_m: float = field(default=0.6, metadata={"gt": 0.0, "max": 10.0, "unit": "m"})
    speed_m_s: float = field(default=0.6, metadata={"gt": 0.0, "max": 2.0, "unit": "m/s"})  # 2 m/s: a run
    goal_tolerance_m: float = field(default=0.15, metadata={"gt": 0.0, "max": 5.0, "unit": "m"})
    safety_margin_m: float = field(default=0.25, metadata={"min": 0.0, "max": 5.0, "unit": "m"})
    # The wheels' commands ramp at most this fast (at the rim): 1 m/s² is what the base's motors are sized for
    # (assets/denir/README.md); a step to cruise speed would spin them on the floor.
    max_accel_m_s2: float = field(default=1.0, metadata={"gt": 0.0, "max": 20.0, "unit": "m/s²"})


@dataclass(frozen=True, kw_only=True)
class DriveParams(PlanParams, SimulationParams):
    """A plan, then a drive."""

    drive: DriveConfig = DriveConfig()


@dataclass(frozen=True)
class DriveMetrics(MetricsRecord):
    """A drive's metrics: the plan's, and the drive's from the base's logged pose and MuJoCo's contacts (all
    None but ``reached_goal`` and ``duration_s`` when no path was found: nothing was driven). Whether and
    when it reached the goal, its final distance from it [m], its contacts with the obstacles and the first's
    time [s], the length it drove [m], the time beyond covering that length at cruise speed [s] (what turning
    and slowing cost), its turns (and those sharper than 30°), its peak yaw rate, its least clearance from
    the obstacles [m], and whether and when it stalled."""

    plan: PlanMetrics
    reached_goal: bool
    duration_s: float
    goal_error_m: float | None = None
    time_to_goal_s: float | None = None
    base_obstacle_contacts: int | None = None
    driven_length_m: float | None = None
    time_beyond_cruise_s: float | None = None
    sharp_turns: int | None = None
    turns: int | None = None
    peak_yaw_rate_rad_s: float | None = None
    driven_min_clearance_m: float | None = None
    first_contact_s: float | None = None
    stalled: bool | None = None
    stall_s: float | None = None


class DriveTask(SimulatedTask[DriveParams, Planned, DriveMetrics], name="drive"):
    """``task = "drive"``."""

    def validate(self, scenario: Scenario[DriveParams]) -> None:
        p = scenario.params
        original = validate_plan(p, scenario.source, p.drive.safety_margin_m, waypoints_free=True)
        world, _ = arena.build(original)
        compile_checked(world.spec, scenario, p.control_dt_s)  # the model builds and its step fits the period

    def build(self, scenario: Scenario[DriveParams]) -> Built[Planned] | Ended[Planned, DriveMetrics]:
        """The path planned with the safety margin, the arena from the map, the base at the start facing the
        path, and the pure-pursuit controller; without a path, the plan's measurement (nothing to drive)."""
        p = scenario.params
        planned = make_plan(p, scenario.source, scenario.seed, p.drive.safety_margin_m)
        plan, grid = planned.plan, planned.original
        path = plan.path
        if not len(path):
            return Ended(planned, Measured(DriveMetrics(plan=planned.metrics, reached_goal=False, duration_s=0.0),
                                           hint=f"{plan.failure}: {plan.hint}"))
        world, walls = arena.build(grid)
        spec = world.spec
        model = compile_checked(spec, scenario, p.control_dt_s)
        heading = path[1] - path[0] if len(path) > 1 else np.array([1.0, 0.0])
        yaw = float(np.arctan2(heading[1], heading[0]))
        root = model.body(BASE_ROOT).jntadr[0]
        qadr = int(model.jnt_qposadr[root])
        start_qpos = model.qpos0.copy()
        start_qpos[qadr:qadr + 3] = [float(path[0][0]), float(path[0][1]), -REST_SINK_M]
        start_qpos[qadr + 3:qadr + 7] = [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]

        def initial_state(model: mujoco.MjModel, data: mujoco.MjData, seed: int) -> None:
            data.qpos[:] = start_qpos

        wheel = resolve(model, mujoco.mjtObj.mjOBJ_BODY, "base/wheel_left")
        wheel_geom = resolve(model, mujoco.mjtObj.mjOBJ_GEOM, "base/wheel_left")
        params = PursuitParams(
            lookahead_m=p.drive.lookahead_m, speed_m_s=p.drive.speed_m_s, goal_tolerance_m=p.drive.goal_tolerance_m,
            wheel_radius_m=float(model.geom_size[wheel_geom][0]), track_m=2 * abs(float(model.body_pos[wheel][1])),
            max_wheel_accel_rad_s2=p.drive.max_accel_m_s2 / float(model.geom_size[wheel_geom][0]),
        )
        controllers = {"base": PurePursuit(path, params, joint="base/root")}  # every other group holds
        markers = path_markers(path)
        robot_geoms = subtree_geoms(model, BASE_ROOT)  # the base and everything it carries
        wall_geoms = [resolve(model, mujoco.mjtObj.mjOBJ_GEOM, w) for w in walls]
        logger = TrajectoryLogger(sites=("base/center",), watch_contacts={"base_obstacle": (robot_geoms, wall_geoms)})
        episode = Episode(model, mujoco.MjData(model), p.duration_s, p.control_dt_s, initial_state, [logger],
                          groups=world.groups)
        waypoints = np.asarray(path, dtype=float)
        handouts = {"base": Handout(reference=lambda t: PathReference(waypoints.copy()))}
        return Built(spec, episode, controllers, logger, planned, lambda t: markers, handouts=handouts)

    def measure(self, params: DriveParams, state: Planned, log: Arrays,
                baselines: Sequence[RowRun] = ()) -> Measured[DriveMetrics]:
        """The drive's metrics from the log (the base's pose and MuJoCo's contacts), with the plan's; where it
        went wrong, for a failed run's reason."""
        p = params
        t = log["time"]
        pos = log["pos/base/center"][:, :2]
        dist = np.linalg.norm(pos - np.array(p.query.goal_m), axis=1)
        at_goal = dist <= p.drive.goal_tolerance_m
        inside = np.flatnonzero(at_goal)
        yaw = driving.yaw_of(log["quat/base/center"])
        turns = driving.turns(t, yaw)
        rate = driving.yaw_rate(t, yaw)
        contacts = log["contacts/base_obstacle"]
        touched = np.flatnonzero(contacts > 0)
        stall = driving.first_stall(t, pos, at_goal)
        clearance = clearance_along(state.original, pos, p.robot.width_m / 2)
        steps = np.linalg.norm(np.diff(pos, axis=0), axis=1)
        # The time a drive took beyond covering its own track at cruise speed: what turning and slowing cost.
        beyond = float(t[inside[0]] - steps[: inside[0]].sum() / p.drive.speed_m_s) if inside.size else None
        metrics = DriveMetrics(
            plan=state.metrics,
            reached_goal=bool(inside.size),
            goal_error_m=float(dist[-1]),
            time_to_goal_s=round(float(t[inside[0]]), 9) if inside.size else None,
            base_obstacle_contacts=int(contacts.max()),
            duration_s=round(float(t[-1]), 9),
            driven_length_m=float(steps.sum()),
            time_beyond_cruise_s=beyond,
            sharp_turns=turns.sharper_than(driving.SHARP_TURN_RAD),
            turns=len(turns.change_rad),
            peak_yaw_rate_rad_s=float(np.abs(rate).max()) if rate.size else 0.0,
            driven_min_clearance_m=finite_or_none(float(clearance.min())),
            first_contact_s=round(float(t[touched[0]]), 9) if touched.size else None,
            stalled=stall is not None,
            stall_s=round(stall.time_s, 9) if stall is not None else None,
        )
        return Measured(metrics, {"target/path": state.plan.path}, hint=where(metrics, log))

    def summary(self, params: DriveParams, metrics: DriveMetrics) -> str:
        m = metrics
        if m.goal_error_m is None:
            return plan_summary(m.plan)
        reached = f"goal reached at {m.time_to_goal_s} s" if m.reached_goal else "goal not reached"
        return (plan_summary(m.plan) + f"; drove it: {reached}, final error {m.goal_error_m:.3f} m, "
                f"{m.sharp_turns} turns sharper than 30°, "
                + (f"driven clearance {m.driven_min_clearance_m:+.3f} m, "
                   if m.driven_min_clearance_m is not None else "no obstacle on the map, ")
                + f"{m.base_obstacle_contacts} base-obstacle contacts")

    def write_files(self, params: DriveParams, out_dir: Path, outcome: Outcome[Any, DriveMetrics]) -> list[str]:
        planned = outcome.state
        assert isinstance(planned, Planned)
        files = plots.plot_plan(params, planned.original, planned.plan, out_dir, params.drive.safety_margin_m)
        if outcome.log:
            write_path_csv(out_dir / "path.csv", planned.plan.path)
            files.append("path.csv")
            files += plots.plot_drive(planned.original, planned.plan.path, outcome.log["pos/base/center"][:, :2],
                                      out_dir)
        return files


def where(metrics: DriveMetrics, log: Arrays) -> str | None:
    """Where a drive went wrong (the first contact with an obstacle, or the stall), for the failure's reason."""
    t, pos = log["time"], log["pos/base/center"]
    out = []
    if metrics.first_contact_s is not None:
        i = int(np.argmin(np.abs(t - metrics.first_contact_s)))
        out.append(f"the robot touched an obstacle at t = {t[i]:.2f} s with its base at "
                   f"({pos[i, 0]:.2f}, {pos[i, 1]:.2f}) m")
    if metrics.stalled and metrics.stall_s is not None:
        i = int(np.argmin(np.abs(t - metrics.stall_s)))
        out.append(f"the base stalled at ({pos[i, 0]:.2f}, {pos[i, 1]:.2f}) m from t = {t[i]:.2f} s "
                   f"(it moved less than {driving.STALL_DISTANCE_M:g} m in {driving.STALL_WINDOW_S:g} s)")
    return "; ".join(out) or None


def path_markers(path: NDArray[np.float64]) -> list[Marker]:
    """The path drawn in the video: blue segments and a green goal."""
    out = [Marker(pos=(float(a[0]), float(a[1]), 0.02), to=(float(b[0]), float(b[1]), 0.02),
                  radius_m=0.05, rgba=(0.1, 0.5, 1.0, 1.0)) for a, b in zip(path[:-1], path[1:])]
    out.append(Marker(pos=(float(path[-1][0]), float(path[-1][1]), 0.05), radius_m=0.2, rgba=(0.1, 0.9, 0.2, 0.8)))
    return out
