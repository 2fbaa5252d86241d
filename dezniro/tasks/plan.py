"""The planning lab: plan on a 2-D occupancy map (``task = "plan"``), and drive the plan in MuJoCo
(``task = "drive"``).

Planners: the lab's hand waypoints, potential fields (linear and quadratic repulsion), PRM with uniform or
Gaussian sampling and Dijkstra, and RRT-Connect; any of them optionally shortcut-smoothed. Every run reports
its length against a near-optimal reference on the same C-space and writes ``path.csv``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.control.pure_pursuit import PurePursuit, PursuitParams
from dezniro.errors import ScenarioError
from dezniro.io import write_text_atomic
from dezniro.paths import ASSETS_DIR
from dezniro.plan import potential, prm, rrt
from dezniro.plan.grid import Footprint, OccupancyMap, dilate, load_map
from dezniro.plan.paths import min_clearance_m, path_length, shortcut
from dezniro.plan.reference import reference_length_m
from dezniro.scenario import Scenario, require_simulation_keys
from dezniro.sim.arena import add_arena
from dezniro.sim.episode import Episode, simulate
from dezniro.sim.model import compile_spec, resolve, subtree_geoms
from dezniro.sim.video import Marker
from dezniro.tasks.base import Metrics, RunContext, TaskResult, build_model

Vec2 = tuple[float, float]


@dataclass(frozen=True)
class MapConfig:
    """The map image (relative to ``assets/``, or absolute), its scale and the world position of its corner."""

    image: str
    resolution_m_per_px: float = field(metadata={"gt": 0.0, "unit": "m/px"})
    origin_m: Vec2 = (-10.1, -10.1)


@dataclass(frozen=True)
class RobotConfig:
    """The robot's footprint for the C-space: a disc of diameter ``width_m`` or a square of that side."""

    width_m: float = field(default=1.0, metadata={"gt": 0.0, "unit": "m"})
    footprint: Footprint = "disc"


@dataclass(frozen=True)
class QueryConfig:
    """Start and goal [m]."""

    start_m: Vec2
    goal_m: Vec2


@dataclass(frozen=True)
class PlannerConfig:
    """Which planner, the resolution edges are checked at, and whether to shortcut the result."""

    kind: Literal["waypoints", "potential", "prm", "rrt-connect"]
    edge_resolution_m: float = field(default=0.0625, metadata={"gt": 0.0, "unit": "m"})
    smooth: bool = False


@dataclass(frozen=True)
class WaypointsConfig:
    """Hand-placed waypoint sets between start and goal; the run reports each one's length and validity."""

    sets: tuple[tuple[Vec2, ...], ...] = field(metadata={"min_len": 1})


@dataclass(frozen=True)
class PotentialConfig:
    """Potential-field gains and limits (dezniro.plan.potential)."""

    variant: potential.Variant
    k_att: float = field(metadata={"gt": 0.0})
    k_rep: float = field(metadata={"min": 0.0})
    step_m: float = field(default=0.05, metadata={"gt": 0.0, "unit": "m"})
    max_steps: int = field(default=5000, metadata={"min": 1})
    influence_m: float = field(default=2.0, metadata={"gt": 0.0, "unit": "m"})
    goal_tolerance_m: float = field(default=0.2, metadata={"gt": 0.0, "unit": "m"})
    stall_window: int = field(default=40, metadata={"min": 2})
    stall_distance_m: float = field(default=0.1, metadata={"gt": 0.0, "unit": "m"})


@dataclass(frozen=True)
class PrmConfig:
    """PRM: samples drawn (pairs, for Gaussian sampling), edge length range [m]."""

    samples: int = field(metadata={"min": 1})
    min_dist_m: float = field(metadata={"min": 0.0, "unit": "m"})
    max_dist_m: float = field(metadata={"gt": 0.0, "unit": "m"})
    sampling: prm.Sampling = "uniform"
    gaussian_sigma_m: float = field(default=0.5, metadata={"gt": 0.0, "unit": "m"})

    def check(self) -> tuple[str, str] | None:
        """min_dist must not exceed max_dist."""
        if self.min_dist_m > self.max_dist_m:
            return "min_dist_m", f"expected at most max_dist_m = {self.max_dist_m:g} m, got {self.min_dist_m:g}"
        return None


@dataclass(frozen=True)
class RrtConfig:
    """RRT-Connect step [m] and iteration limit."""

    step_m: float = field(default=1.0, metadata={"gt": 0.0, "unit": "m"})
    max_iterations: int = field(default=5000, metadata={"min": 1})


@dataclass(frozen=True)
class PlanParams:
    """The planning task's sections of a scenario file; the selected planner's section is required."""

    map: MapConfig
    query: QueryConfig
    planner: PlannerConfig
    robot: RobotConfig = RobotConfig()
    waypoints: WaypointsConfig | None = None
    potential: PotentialConfig | None = None
    prm: PrmConfig | None = None
    rrt: RrtConfig | None = None


@dataclass(frozen=True)
class DriveConfig:
    """Path following in MuJoCo: pure pursuit gains, and the margin the plan keeps from obstacles."""

    lookahead_m: float = field(default=0.6, metadata={"gt": 0.0, "unit": "m"})
    speed_m_s: float = field(default=0.6, metadata={"gt": 0.0, "unit": "m/s"})
    goal_tolerance_m: float = field(default=0.15, metadata={"gt": 0.0, "unit": "m"})
    safety_margin_m: float = field(default=0.25, metadata={"min": 0.0, "unit": "m"})


@dataclass(frozen=True)
class DriveParams(PlanParams):
    """A plan, then a drive."""

    drive: DriveConfig = DriveConfig()


_SECTION = {"waypoints": "waypoints", "potential": "potential", "prm": "prm", "rrt-connect": "rrt"}


def map_path(config: MapConfig) -> Path:
    """The map file: absolute, or relative to ``assets/``."""
    path = Path(config.image)
    return path if path.is_absolute() else ASSETS_DIR / path


@dataclass
class Plan:
    """A planner's output and what the plots need."""

    path: NDArray[np.float64]
    metrics: Metrics
    failure: str | None = None
    hint: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def _cspace(p: PlanParams, source: Path, margin_m: float = 0.0) -> tuple[OccupancyMap, OccupancyMap]:
    try:
        original = load_map(map_path(p.map), p.map.resolution_m_per_px, p.map.origin_m)
    except ScenarioError as err:
        raise ScenarioError(f"{source}: key 'map.image': {err}") from err
    return original, dilate(original, p.robot.footprint, p.robot.width_m + 2 * margin_m)


def run_planner(p: PlanParams, cspace: OccupancyMap, seed: int) -> Plan:
    """Plan from start to goal on the C-space with the configured planner (no smoothing here)."""
    start, goal = np.array(p.query.start_m), np.array(p.query.goal_m)
    res = p.planner.edge_resolution_m
    rng = np.random.default_rng(seed)
    kind = p.planner.kind
    if kind == "waypoints":
        assert p.waypoints is not None
        metrics: Metrics = {}
        best: NDArray[np.float64] | None = None
        for i, points in enumerate(p.waypoints.sets, start=1):
            path = np.vstack([start, np.array(points, dtype=float).reshape(-1, 2), goal])
            valid = bool(cspace.segments_free(path[:-1], path[1:], res).all())
            metrics[f"set_{i}_length_m"] = path_length(path)
            metrics[f"set_{i}_valid"] = valid
            if valid and (best is None or path_length(path) < path_length(best)):
                best = path
        if best is None:
            return Plan(np.zeros((0, 2)), metrics, "no waypoint set is collision-free in the C-space",
                        "move the waypoints away from the dilated obstacles")
        return Plan(best, metrics)
    if kind == "potential":
        assert p.potential is not None
        c = p.potential
        params = potential.FieldParams(c.k_att, c.k_rep, c.variant, c.step_m, c.max_steps, c.influence_m,
                                       c.goal_tolerance_m, c.stall_window, c.stall_distance_m)
        fieldmap = potential.PotentialField(cspace, goal, params)
        trajectory, outcome = fieldmap.descend(start)
        end = trajectory[-1]
        metrics = {"steps": len(trajectory) - 1, "end_x_m": float(end[0]), "end_y_m": float(end[1]),
                   "outcome": outcome}
        extra = {"field": fieldmap, "trajectory": trajectory}
        if outcome != "goal":
            what = {"stalled": "stalled in a local minimum", "collision": "ran into an obstacle",
                    "step_limit": "ran out of steps"}[outcome]
            return Plan(np.zeros((0, 2)), metrics, f"the potential field {what} at ({end[0]:.2f}, {end[1]:.2f}) m",
                        "change k_rep or influence_m, or use a sampling planner", extra)
        return Plan(np.vstack([trajectory, goal]), metrics, extra=extra)
    if kind == "prm":
        assert p.prm is not None
        c2 = p.prm
        samples = (prm.sample_uniform(cspace, c2.samples, rng) if c2.sampling == "uniform"
                   else prm.sample_gaussian(cspace, c2.samples, c2.gaussian_sigma_m, rng))
        roadmap = prm.build_roadmap(cspace, samples.accepted, c2.min_dist_m, c2.max_dist_m, res)
        result = prm.query(roadmap, cspace, start, goal)
        metrics = {"samples_drawn": c2.samples * (2 if c2.sampling == "gaussian" else 1),
                   "samples_accepted": len(samples.accepted), "roadmap_nodes": len(roadmap.nodes),
                   "roadmap_edges": len(roadmap.edges)}
        extra = {"samples": samples, "roadmap": roadmap}
        if not len(result.path):
            return Plan(np.zeros((0, 2)), metrics, "the roadmap does not connect start and goal",
                        "draw more samples or raise max_dist_m", extra)
        return Plan(result.path, metrics, extra=extra)
    assert p.rrt is not None
    out = rrt.rrt_connect(cspace, start, goal, p.rrt.step_m, p.rrt.max_iterations, res, rng)
    metrics = {"iterations": out.iterations, "tree_nodes": int(sum(len(t[0]) for t in out.trees))}
    extra = {"trees": out.trees}
    if not len(out.path):
        return Plan(np.zeros((0, 2)), metrics, "the two trees did not meet",
                    "raise rrt.max_iterations or rrt.step_m", extra)
    return Plan(out.path, metrics, extra=extra)


def plan_summary(m: Metrics) -> str:
    """One line: the path against the optimum, the planning time, the clearance."""
    if not m.get("path_found"):
        return f"no path (planned for {float(m['planning_wall_s']):.3f} s)"  # type: ignore[arg-type]
    return (f"path {float(m['path_length_m']):.2f} m = {float(m['length_ratio']):.3f} x optimal "  # type: ignore[arg-type]
            f"({float(m['optimal_length_m']):.2f} m), planned in {float(m['planning_wall_s']):.3f} s, "  # type: ignore[arg-type]
            f"min clearance {float(m['min_clearance_m']):+.3f} m")  # type: ignore[arg-type]


def write_path_csv(path_file: Path, path: NDArray[np.float64]) -> None:
    """``x_m,y_m`` per row, start to goal."""
    lines = ["x_m,y_m"] + [f"{x:.6f},{y:.6f}" for x, y in path]
    write_text_atomic(path_file, "\n".join(lines) + "\n")


class PlanTask:
    """``task = "plan"``: plan on the map, measure, plot; no physics."""

    name: ClassVar[str] = "plan"
    Params: ClassVar[type] = PlanParams

    def margin_m(self, scenario: Scenario) -> float:
        return 0.0

    def validate(self, scenario: Scenario) -> None:
        p: PlanParams = scenario.params
        src = scenario.source
        section = _SECTION[p.planner.kind]
        if getattr(p, section) is None:
            raise ScenarioError(f"{src}: key '{section}': missing; planner.kind = '{p.planner.kind}' needs it")
        _, cspace = _cspace(p, src, self.margin_m(scenario))
        what = f"{p.robot.width_m + 2 * self.margin_m(scenario):g} m {p.robot.footprint}"
        for key, point in (("query.start_m", p.query.start_m), ("query.goal_m", p.query.goal_m)):
            if cspace.is_occupied(np.array([point]))[0]:
                raise ScenarioError(
                    f"{src}: key '{key}': ({point[0]:g}, {point[1]:g}) m lies inside an obstacle of the C-space "
                    f"(the map dilated for a {what} robot); choose a free point"
                )

    def metric_names(self, scenario: Scenario) -> set[str]:
        p: PlanParams = scenario.params
        names = {"path_found", "path_length_m", "raw_path_length_m", "optimal_length_m", "length_ratio",
                 "planning_wall_s", "min_clearance_m", "waypoints"}
        kind = p.planner.kind
        if kind == "waypoints" and p.waypoints is not None:
            for i in range(1, len(p.waypoints.sets) + 1):
                names |= {f"set_{i}_length_m", f"set_{i}_valid"}
        elif kind == "potential":
            names |= {"steps", "end_x_m", "end_y_m", "outcome"}
        elif kind == "prm":
            names |= {"samples_drawn", "samples_accepted", "roadmap_nodes", "roadmap_edges"}
        else:
            names |= {"iterations", "tree_nodes"}
        return names

    def plan(self, scenario: Scenario) -> tuple[Plan, OccupancyMap, OccupancyMap]:
        """Plan, smooth if asked, and measure against the reference."""
        p: PlanParams = scenario.params
        original, cspace = _cspace(p, scenario.source, self.margin_m(scenario))
        t0 = time.perf_counter()
        plan = run_planner(p, cspace, scenario.common.seed)
        raw = plan.path
        if len(raw) and p.planner.smooth:
            plan.path = shortcut(cspace, raw, p.planner.edge_resolution_m)
        wall = time.perf_counter() - t0
        start, goal = np.array(p.query.start_m), np.array(p.query.goal_m)
        optimal = reference_length_m(cspace, start, goal, p.planner.edge_resolution_m)
        found = bool(len(plan.path))
        plan.metrics.update({
            "path_found": found,
            "path_length_m": path_length(plan.path) if found else None,
            "raw_path_length_m": path_length(raw) if found else None,
            "optimal_length_m": optimal,
            "length_ratio": path_length(plan.path) / optimal if found else None,
            "planning_wall_s": wall,
            "min_clearance_m": min_clearance_m(original, plan.path, p.robot.width_m / 2) if found else None,
            "waypoints": len(plan.path),
        })
        plan.extra["raw_path"] = raw
        return plan, original, cspace

    def run(self, scenario: Scenario, ctx: RunContext) -> TaskResult:
        plan, original, cspace = self.plan(scenario)
        files = []
        if len(plan.path):
            write_path_csv(ctx.out_dir / "path.csv", plan.path)
            files.append("path.csv")
        from dezniro.plots import plot_plan

        files += plot_plan(scenario.params, original, plan, ctx.out_dir)
        reason_hint = f"{plan.failure}: {plan.hint}" if plan.failure else None
        return TaskResult(metrics=plan.metrics, files=files, hint=reason_hint, summary=plan_summary(plan.metrics))


class DriveTask(PlanTask):
    """``task = "drive"``: plan with the configured planner (on a C-space with a safety margin), then drive
    the wheeled base along the path in MuJoCo with pure pursuit."""

    name: ClassVar[str] = "drive"
    Params: ClassVar[type] = DriveParams

    def margin_m(self, scenario: Scenario) -> float:
        return float(scenario.params.drive.safety_margin_m)

    def validate(self, scenario: Scenario) -> None:
        require_simulation_keys(scenario)
        super().validate(scenario)
        build_model(scenario)

    def metric_names(self, scenario: Scenario) -> set[str]:
        return super().metric_names(scenario) | {
            "reached_goal", "goal_error_m", "time_to_goal_s", "base_obstacle_contacts", "duration_s",
            "driven_length_m",
        }

    def episode(self, scenario: Scenario, path: NDArray[np.float64], grid: OccupancyMap) -> tuple[Episode, list[str]]:
        """The arena from the map, the base at the start facing the path, and the pure-pursuit controller."""
        p: DriveParams = scenario.params
        spec, _ = build_model(scenario)
        walls = add_arena(spec, grid)
        heading = path[1] - path[0] if len(path) > 1 else np.array([1.0, 0.0])
        yaw = float(np.arctan2(heading[1], heading[0]))
        key = spec.key("home")
        qpos = list(key.qpos)
        qpos[0:2] = [float(path[0][0]), float(path[0][1])]
        qpos[3:7] = [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]
        key.qpos = qpos
        model = compile_spec(spec)
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, resolve(model, mujoco.mjtObj.mjOBJ_KEY, "home"))
        wheel = resolve(model, mujoco.mjtObj.mjOBJ_BODY, "wheel_left")
        wheel_geom = resolve(model, mujoco.mjtObj.mjOBJ_GEOM, "wheel_left")
        params = PursuitParams(
            lookahead_m=p.drive.lookahead_m, speed_m_s=p.drive.speed_m_s, goal_tolerance_m=p.drive.goal_tolerance_m,
            wheel_radius_m=float(model.geom_size[wheel_geom][0]), track_m=2 * abs(float(model.body_pos[wheel][1])),
        )
        controller = PurePursuit(path, params)
        markers = [Marker(pos=(float(a[0]), float(a[1]), 0.02), to=(float(b[0]), float(b[1]), 0.02),
                          radius_m=0.05, rgba=(0.1, 0.5, 1.0, 1.0)) for a, b in zip(path[:-1], path[1:])]
        markers.append(Marker(pos=(float(path[-1][0]), float(path[-1][1]), 0.05), radius_m=0.2,
                              rgba=(0.1, 0.9, 0.2, 0.8)))
        episode = Episode(spec, model, data, controller, log_sites=("base",), markers=lambda t: markers)
        return episode, walls

    def measure(
        self, scenario: Scenario, ctx: RunContext | None
    ) -> tuple[Plan, OccupancyMap, Episode | None, dict[str, NDArray[Any]]]:
        """Plan, then drive (``ctx`` None: headless, nothing written); the metrics go into the plan's."""
        p: DriveParams = scenario.params
        c = scenario.common
        plan, original, _ = self.plan(scenario)
        if not len(plan.path):
            plan.metrics.update({"reached_goal": False, "goal_error_m": None, "time_to_goal_s": None,
                                 "base_obstacle_contacts": None, "duration_s": 0.0, "driven_length_m": None})
            return plan, original, None, {}
        episode, walls = self.episode(scenario, plan.path, original)
        model = episode.model
        base_geoms = subtree_geoms(model, "base")
        wall_geoms = [resolve(model, mujoco.mjtObj.mjOBJ_GEOM, w) for w in walls]
        episode.watch_contacts = {"base_obstacle": (base_geoms, wall_geoms)}
        video_path = ctx.out_dir / "video.mp4" if ctx is not None and ctx.video else None
        log, _ = simulate(episode, c.duration_s, c.control_dt_s, video_path, c.video, ctx.progress if ctx else None)
        arrays = log.arrays()
        pos = arrays["pos/base"][:, :2]
        dist = np.linalg.norm(pos - np.array(p.query.goal_m), axis=1)
        inside = np.flatnonzero(dist <= p.drive.goal_tolerance_m)
        plan.metrics.update({
            "reached_goal": bool(inside.size),
            "goal_error_m": float(dist[-1]),
            "time_to_goal_s": round(float(arrays["time"][inside[0]]), 9) if inside.size else None,
            "base_obstacle_contacts": int(arrays["contacts/base_obstacle"].max()),
            "duration_s": round(float(arrays["time"][-1]), 9),
            "driven_length_m": float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum()),
        })
        arrays["target/path"] = plan.path
        return plan, original, episode, arrays

    def run(self, scenario: Scenario, ctx: RunContext) -> TaskResult:
        from dezniro.plots import plot_drive, plot_plan

        plan, original, episode, arrays = self.measure(scenario, ctx)
        files = plot_plan(scenario.params, original, plan, ctx.out_dir)
        if episode is None:
            return TaskResult(metrics=plan.metrics, files=files, hint=f"{plan.failure}: {plan.hint}",
                              summary=plan_summary(plan.metrics))
        write_path_csv(ctx.out_dir / "path.csv", plan.path)
        files.append("path.csv")
        files += plot_drive(original, plan.path, arrays["pos/base"][:, :2], ctx.out_dir)
        m = plan.metrics
        drove = (f"; drove it: goal reached at {m['time_to_goal_s']} s, final error {float(m['goal_error_m']):.3f} m, "  # type: ignore[arg-type]
                 f"{m['base_obstacle_contacts']} base-obstacle contacts")
        return TaskResult(metrics=m, arrays=arrays, spec=episode.spec, files=files, summary=plan_summary(m) + drove)
