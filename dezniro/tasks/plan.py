"""The planning lab's planning (``task = "plan"``): plan on a 2-D occupancy map, measure, plot; no physics.

Planners (``dezniro.plan.planners``): the lab's hand waypoints, potential fields (linear and quadratic
repulsion), PRM with uniform or Gaussian sampling and Dijkstra, and RRT-Connect; any of them optionally
shortcut-smoothed. Every run reports its length against a near-optimal reference on the same C-space and
writes ``path.csv``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from dezniro import plots
from dezniro.errors import ScenarioError
from dezniro.io import write_text_atomic
from dezniro.metrics.record import MetricsRecord
from dezniro.paths import ASSETS_DIR
from dezniro.plan.clearance import DiscChecker, DistanceField
from dezniro.plan.grid import Checker, Footprint, OccupancyMap, dilate, load_map
from dezniro.plan.paths import min_clearance_m, path_length, shortcut
from dezniro.plan.planners import (
    PLANNERS,
    PathFileConfig,
    Plan,
    PlannerMetrics,
    PotentialConfig,
    PrmConfig,
    ReferenceConfig,
    RrtConfig,
    Space,
    WaypointsConfig,
    read_path_csv,
)
from dezniro.plan.reference import reference_length_m
from dezniro.scenario import Scenario
from dezniro.tasks.base import ComputedTask, Measured, Outcome

Vec2 = tuple[float, float]


@dataclass(frozen=True)
class MapConfig:
    """The map image (relative to ``assets/``, or absolute), its scale and the world position of its corner."""

    image: str
    resolution_m_per_px: float = field(metadata={"gt": 0.0, "max": 10.0, "unit": "m/px"})
    origin_m: Vec2 = field(default=(-10.1, -10.1), metadata={"min": -1e4, "max": 1e4, "unit": "m"})


@dataclass(frozen=True)
class RobotConfig:
    """The robot's footprint for the C-space: a disc of diameter ``width_m`` or a square of that side."""

    width_m: float = field(default=1.0, metadata={"gt": 0.0, "max": 10.0, "unit": "m"})
    footprint: Footprint = "disc"


@dataclass(frozen=True)
class QueryConfig:
    """Start and goal [m]."""

    start_m: Vec2 = field(metadata={"min": -1e4, "max": 1e4, "unit": "m"})
    goal_m: Vec2 = field(metadata={"min": -1e4, "max": 1e4, "unit": "m"})


@dataclass(frozen=True)
class PlannerConfig:
    """Which planner, how paths are checked, and whether to shortcut the result.

    ``collision``: ``exact`` (the default) checks the robot's disc against the map's obstacle squares with a
    distance field (``dezniro.plan.clearance``): a path it accepts never overlaps an obstacle. ``lab-pixels``
    is the lab's check: points in the dilated pixel C-space every ``edge_resolution_m`` along a segment,
    exact only to about a pixel.
    """

    kind: Literal["waypoints", "potential", "prm", "rrt-connect", "reference", "path"]
    edge_resolution_m: float = field(default=0.0625, metadata={"gt": 0.0, "max": 1.0, "unit": "m"})
    smooth: bool = False
    collision: Literal["exact", "lab-pixels"] = "exact"


@dataclass(frozen=True, kw_only=True)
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
    reference: ReferenceConfig | None = None
    path: PathFileConfig | None = None


def map_path(config: MapConfig) -> Path:
    """The map file: absolute, or relative to ``assets/``."""
    path = Path(config.image)
    return path if path.is_absolute() else ASSETS_DIR / path


def planner_config(p: PlanParams) -> Any:
    """The selected planner's own section (or its default, for a planner with nothing to set)."""
    kind = PLANNERS[p.planner.kind]
    return getattr(p, kind.section) or kind.default


Polygon = tuple[Vec2, ...]  # a convex polygon's corners, counter-clockwise [m]
# The map file, its modification time [ns], scale [m/px], origin [m], and the obstacles added to it.
MapKey = tuple[Path, int, float, Vec2, tuple[Polygon, ...]]


def map_key(p: PlanParams, obstacles: tuple[Polygon, ...] = ()) -> MapKey:
    """What a map read from its file depends on: what the caches below are kept by. ``obstacles``: convex
    polygons that stand on the map but not in its image (furniture a scenario places), occupied in it."""
    image = map_path(p.map)
    try:
        mtime_ns = image.stat().st_mtime_ns
    except OSError:
        mtime_ns = -1  # load_map says what is wrong with the file
    return image, mtime_ns, p.map.resolution_m_per_px, p.map.origin_m, obstacles


def cspace_of(p: PlanParams, source: Path, margin_m: float = 0.0,
              obstacles: tuple[Polygon, ...] = ()) -> tuple[OccupancyMap, OccupancyMap]:
    """The map and its C-space (dilated by the robot's footprint plus twice the margin), read-only and kept
    per map file (and its time), scale, added obstacles and footprint: every planner and seed of a process
    shares them."""
    key = map_key(p, obstacles)
    try:
        return _original(key), _cspace(key, p.robot.footprint, p.robot.width_m + 2 * margin_m)
    except ScenarioError as err:
        raise ScenarioError(f"{source}: key 'map.image': {err}") from err


@functools.lru_cache(maxsize=8)
def _original(key: MapKey) -> OccupancyMap:
    image, _, resolution_m, origin_m, obstacles = key
    grid = load_map(image, resolution_m, origin_m)
    for polygon in obstacles:  # a cell is occupied where its centre lies inside (on the left of every edge)
        ny, nx = grid.shape
        centres = grid.cell_centres(*np.meshgrid(np.arange(nx), np.arange(ny)))
        inside = np.ones((ny, nx), dtype=bool)
        corners = np.asarray(polygon, dtype=float)
        for a, b in zip(corners, np.roll(corners, -1, axis=0)):
            edge, rel = b - a, centres - a
            inside &= edge[0] * rel[..., 1] - edge[1] * rel[..., 0] >= 0
        grid.occupied[inside] = True
    grid.occupied.setflags(write=False)  # shared: nobody may change a map in place
    return grid


@functools.lru_cache(maxsize=16)
def _cspace(key: MapKey, footprint: Footprint, width_m: float) -> OccupancyMap:
    cspace = dilate(_original(key), footprint, width_m)
    cspace.occupied.setflags(write=False)
    return cspace


@functools.lru_cache(maxsize=8)
def _distance_field(key: MapKey) -> DistanceField:
    return DistanceField.of(_original(key))


@functools.lru_cache(maxsize=16)
def _disc_checker(key: MapKey, radius_m: float) -> DiscChecker:
    """The exact check of one disc on one map, kept like its distance field: building one (its boolean
    lattice) takes 10 ms and leaves the caches cold for the planner that follows."""
    return DiscChecker(_original(key), radius_m, _distance_field(key))


_OPTIMA: dict[tuple[Any, ...], float] = {}  # the reference's length per map file (and its time), robot, query, check


def optimal_length_m(p: PlanParams, space: Space, margin_m: float, obstacles: tuple[Polygon, ...] = ()) -> float:
    """The reference's length on this map, robot, query and check, computed in ``space`` (the plan's own) once
    per process: it is the same for every planner and seed."""
    key = (map_key(p, obstacles), p.map, p.robot, p.query, p.planner.collision, p.planner.edge_resolution_m, margin_m)
    if key not in _OPTIMA:
        _OPTIMA[key] = reference_length_m(space.cspace, space.checker, np.array(p.query.start_m),
                                          np.array(p.query.goal_m), p.planner.edge_resolution_m)
    return _OPTIMA[key]


def checker_radius_m(p: PlanParams, margin_m: float) -> float:
    """The disc the exact check keeps clear: the robot's (a square's circumscribed disc) plus the margin."""
    half = p.robot.width_m / 2
    return (half * math.sqrt(2) if p.robot.footprint == "square" else half) + margin_m


def space_of(p: PlanParams, source: Path, margin_m: float = 0.0,
             obstacles: tuple[Polygon, ...] = ()) -> tuple[OccupancyMap, Space]:
    """The map (with ``obstacles``), and the space its planners plan in: the lab's C-space and the checker
    ``planner.collision`` names (the map's checkers, like its C-space, are built once per map file and kept)."""
    original, cspace = cspace_of(p, source, margin_m, obstacles)
    if p.planner.collision == "lab-pixels":
        return original, Space(cspace, cspace)
    return original, Space(cspace, _disc_checker(map_key(p, obstacles), checker_radius_m(p, margin_m)))


def finite_or_none(value: float) -> float | None:
    """A clearance with no obstacle on the map is infinite: recorded as None (JSON has no infinity)."""
    return value if math.isfinite(value) else None


def plan_summary(m: PlanMetrics) -> str:
    """One line: the path against the optimum, the planning time, the clearance."""
    if not m.path_found or m.path_length_m is None:
        return f"no path (planned for {m.planning_wall_s:.3f} s)"
    ratio = (f" = {m.length_ratio:.3f} x optimal ({m.optimal_length_m:.2f} m)"
             if m.length_ratio is not None and m.optimal_length_m is not None else "")
    clearance = (f"min clearance {m.min_clearance_m:+.3f} m" if m.min_clearance_m is not None
                 else "no obstacle on the map")
    return f"path {m.path_length_m:.2f} m{ratio}, planned in {m.planning_wall_s:.3f} s, {clearance}"


def write_path_csv(path_file: Path, path: NDArray[np.float64]) -> None:
    """``x_m,y_m`` per row, start to goal."""
    lines = ["x_m,y_m"] + [f"{x:.6f},{y:.6f}" for x, y in path]
    write_text_atomic(path_file, "\n".join(lines) + "\n")


def validate_plan(p: PlanParams, src: Path, margin_m: float, waypoints_free: bool = False) -> OccupancyMap:
    """The selected planner's section exists; start and goal (and, with ``waypoints_free``, every hand waypoint:
    a drive has nothing to follow otherwise) are free in the C-space. Returns the map."""
    section = PLANNERS[p.planner.kind].section
    if planner_config(p) is None:
        raise ScenarioError(f"{src}: key '{section}': missing; planner.kind = '{p.planner.kind}' needs it")
    original, space = space_of(p, src, margin_m)
    what = f"{p.robot.width_m + 2 * margin_m:g} m {p.robot.footprint}"
    checker = space.checker
    x0, x1, y0, y1 = original.extent_m
    points = [("query.start_m", p.query.start_m), ("query.goal_m", p.query.goal_m)]
    if p.planner.kind == "waypoints" and p.waypoints is not None:
        points += [(f"waypoints.sets[{i}][{j}]", w) for i, s in enumerate(p.waypoints.sets) for j, w in enumerate(s)]
    goals = [(f"prm.more_goals_m[{i}]", g) for i, g in enumerate(p.prm.more_goals_m)] if (
        p.planner.kind == "prm" and p.prm is not None) else []
    points += goals
    for key, (x, y) in points:
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            raise ScenarioError(f"{src}: key '{key}': ({x:g}, {y:g}) m lies outside the map (x from {x0:g} to "
                                f"{x1:g} m, y from {y0:g} to {y1:g} m)")
    if np.linalg.norm(np.subtract(p.query.goal_m, p.query.start_m)) < p.map.resolution_m_per_px:
        raise ScenarioError(f"{src}: key 'query.goal_m': the goal is the start (within a map cell, "
                            f"{p.map.resolution_m_per_px:g} m): nothing to plan; choose another goal")
    for key, point in (("query.start_m", p.query.start_m), ("query.goal_m", p.query.goal_m), *goals):
        if checker.is_occupied(np.array([point]))[0]:
            raise ScenarioError(
                f"{src}: key '{key}': ({point[0]:g}, {point[1]:g}) m lies inside an obstacle of the C-space "
                f"(the map dilated for a {what} robot); choose a free point"
            )
    if p.planner.kind == "path":
        check_path_file(p, src, checker, what)
    if waypoints_free and p.planner.kind == "waypoints" and p.waypoints is not None:
        check_waypoints_free(p.waypoints, src, checker, what)
    return original


def check_path_file(p: PlanParams, src: Path, cspace: Checker, what: str) -> None:
    """A path file reads, runs from the query's start to its goal (within half a map cell), and every point
    of it is free in the C-space."""
    assert p.path is not None
    try:
        path = read_path_csv(Path(p.path.file))
    except ValueError as err:
        raise ScenarioError(f"{src}: key 'path.file': {err}") from None
    tol = p.map.resolution_m_per_px / 2
    for which, end, key, point in (("start", path[0], "query.start_m", p.query.start_m),
                                   ("end", path[-1], "query.goal_m", p.query.goal_m)):
        if np.linalg.norm(end - np.array(point)) > tol:
            raise ScenarioError(
                f"{src}: key 'path.file': the path must {which} at {key} = ({point[0]:g}, {point[1]:g}) m "
                f"(within {tol:g} m), but its {which} is ({end[0]:g}, {end[1]:g}) m"
            )
    inside = np.flatnonzero(cspace.is_occupied(path))
    if inside.size:
        x, y = path[inside[0]]
        raise ScenarioError(f"{src}: key 'path.file': point {inside[0] + 1} ({x:g}, {y:g}) m lies inside an "
                            f"obstacle of the C-space (the map dilated for a {what} robot)")


def check_waypoints_free(waypoints: WaypointsConfig, src: Path, cspace: Checker, what: str) -> None:
    """Every hand waypoint lies in the free C-space."""
    for i, points in enumerate(waypoints.sets):
        inside = np.flatnonzero(cspace.is_occupied(np.array(points, dtype=float).reshape(-1, 2)))
        if inside.size:
            x, y = points[inside[0]]
            raise ScenarioError(
                f"{src}: key 'waypoints.sets[{i}][{inside[0]}]': ({x:g}, {y:g}) m lies inside an obstacle of the "
                f"C-space (the map dilated for a {what} robot); move it to a free point"
            )


@dataclass(frozen=True)
class PlanMetrics(MetricsRecord):
    """A plan's metrics: whether a path was found, its length (and before smoothing) against the reference's
    near-optimal one [m], the planning time [s, wall clock], the path's least clearance from the obstacles
    [m] (None: no obstacle on the map), its waypoints, and the planner's own measures."""

    path_found: bool
    path_length_m: float | None
    raw_path_length_m: float | None
    optimal_length_m: float | None
    length_ratio: float | None
    planning_wall_s: float
    min_clearance_m: float | None
    waypoints: int
    planner: PlannerMetrics


@dataclass(frozen=True)
class Planned:
    """A plan as the plan and drive tasks keep it: the planner's output (path, failure, what its figure
    draws), the map it planned on, and its metrics."""

    plan: Plan
    original: OccupancyMap
    metrics: PlanMetrics


def make_plan(p: PlanParams, source: Path, seed: int, margin_m: float,
              obstacles: tuple[Polygon, ...] = ()) -> Planned:
    """Plan with the selected planner (on the map with ``obstacles``), smooth if asked, and measure against the
    reference."""
    original, space = space_of(p, source, margin_m, obstacles)
    start, goal = np.array(p.query.start_m), np.array(p.query.goal_m)
    res = p.planner.edge_resolution_m
    t0 = time.perf_counter()
    plan = PLANNERS[p.planner.kind].plan(planner_config(p), space, start, goal, res, np.random.default_rng(seed))
    raw = plan.path
    if len(raw) and p.planner.smooth:
        plan.path = shortcut(space.checker, raw, res)
    wall = time.perf_counter() - t0
    optimal = optimal_length_m(p, space, margin_m, obstacles)
    found = bool(len(plan.path))
    metrics = PlanMetrics(
        path_found=found,
        path_length_m=path_length(plan.path) if found else None,
        raw_path_length_m=path_length(raw) if found else None,
        optimal_length_m=optimal if math.isfinite(optimal) else None,  # None: the reference found no path
        length_ratio=path_length(plan.path) / optimal if found and math.isfinite(optimal) else None,
        planning_wall_s=wall,
        min_clearance_m=finite_or_none(min_clearance_m(original, plan.path, p.robot.width_m / 2)) if found else None,
        waypoints=len(plan.path),
        planner=plan.metrics,
    )
    plan.figure = dataclasses.replace(plan.figure, raw_path=raw)
    return Planned(plan, original, metrics)


class PlanTask(ComputedTask[PlanParams, Planned, PlanMetrics], name="plan"):
    """``task = "plan"``: plan on the map, measure, plot; no physics."""

    def validate(self, scenario: Scenario[PlanParams]) -> None:
        validate_plan(scenario.params, scenario.source, 0.0)

    def compute(self, scenario: Scenario[PlanParams]) -> tuple[Planned, Measured[PlanMetrics]]:
        planned = make_plan(scenario.params, scenario.source, scenario.seed, 0.0)
        plan = planned.plan
        return planned, Measured(planned.metrics, hint=f"{plan.failure}: {plan.hint}" if plan.failure else None)

    def summary(self, params: PlanParams, metrics: PlanMetrics) -> str:
        return plan_summary(metrics)

    def write_files(self, params: PlanParams, out_dir: Path, outcome: Outcome[Any, PlanMetrics]) -> list[str]:
        planned = outcome.state
        assert isinstance(planned, Planned)
        files = []
        if len(planned.plan.path):
            write_path_csv(out_dir / "path.csv", planned.plan.path)
            files.append("path.csv")
        return files + plots.plot_plan(params, planned.original, planned.plan, out_dir)
