"""Every planner by kind: its section of a scenario file, its configuration, its metrics, and the call.

A planner takes its configuration, the ``Space`` (the lab's pixel C-space, and the collision checker every
path is checked against), start and goal [m], the edge-check resolution [m] and a seeded generator, and
returns a ``Plan``. Adding one is a config dataclass, a function and one row of ``PLANNERS``; the plan task
never branches on the kind.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from dezniro.metrics.record import MetricsRecord, family
from dezniro.plan import potential, prm, rrt
from dezniro.plan.grid import Checker, OccupancyMap
from dezniro.plan.paths import path_length
from dezniro.plan.reference import reference_path

Vec2 = tuple[float, float]


@dataclass(frozen=True)
class WaypointSetMetrics(MetricsRecord):
    """One hand waypoint set: its length [m] and whether it is collision-free."""

    length_m: float
    valid: bool


@dataclass(frozen=True)
class WaypointsMetrics(MetricsRecord):
    """The hand waypoints: every set's (``set_1_length_m``, ``set_1_valid``, ...)."""

    sets: Mapping[str, WaypointSetMetrics] = family("set_{}_")


@dataclass(frozen=True)
class PotentialMetrics(MetricsRecord):
    """The potential field's descent: its steps, where it ended [m], and how (goal, stalled, collision,
    step_limit)."""

    steps: int
    end_x_m: float
    end_y_m: float
    outcome: str


@dataclass(frozen=True)
class LazyMetrics(MetricsRecord):
    """Lazy PRM's work: the edges it checked and the searches it ran."""

    edges_checked: int
    searches: int


@dataclass(frozen=True)
class GoalMetrics(MetricsRecord):
    """One more goal answered by the same roadmap: its path's length [m] (None: the roadmap does not reach
    it)."""

    length_m: float | None


@dataclass(frozen=True)
class MoreGoalsMetrics(MetricsRecord):
    """One roadmap answering many queries: the goals asked beyond the first and how many it reaches, the
    time of the first query on the built roadmap (joining start and goal, then Dijkstra to the goal), of the
    one search from the start that serves every other goal, and of each further goal on average [s]."""

    more_goals: int
    more_goals_found: int
    first_query_wall_s: float
    start_tree_wall_s: float
    per_goal_wall_s: float
    goal: Mapping[str, GoalMetrics] = family("more_goal_{}_")


@dataclass(frozen=True)
class ResampleMetrics(MetricsRecord):
    """Resampling around isolated nodes: how many nodes had fewer edges than asked before and after, and the
    samples added around them."""

    isolated_before: int
    isolated_after: int
    resampled_nodes: int


@dataclass(frozen=True)
class PrmMetrics(MetricsRecord):
    """PRM's samples drawn and accepted, and its roadmap's nodes and edges (Lazy PRM's work too)."""

    samples_drawn: int
    samples_accepted: int
    roadmap_nodes: int
    roadmap_edges: int
    lazy: LazyMetrics | None = None
    many: MoreGoalsMetrics | None = None
    resampling: ResampleMetrics | None = None


@dataclass(frozen=True)
class RrtMetrics(MetricsRecord):
    """RRT-Connect's iterations and the two trees' nodes."""

    iterations: int
    tree_nodes: int


@dataclass(frozen=True)
class NoPlannerMetrics(MetricsRecord):
    """A planner with no measures of its own (the reference)."""


@dataclass(frozen=True)
class PathFileMetrics(MetricsRecord):
    """A path read from a file: whether it is collision-free on this map and robot."""

    file_path_valid: bool


PlannerMetrics = WaypointsMetrics | PotentialMetrics | PrmMetrics | RrtMetrics | NoPlannerMetrics | PathFileMetrics


@dataclass(frozen=True)
class Space:
    """Where a planner plans: the lab's pixel C-space (the potential field's obstacles, the plots) and the
    checker every path's points and segments are checked against."""

    cspace: OccupancyMap
    checker: Checker


@dataclass(frozen=True)
class Figure:
    """What a planner's figure draws beside the path: PRM's samples and roadmap, RRT-Connect's trees, the
    potential field and its descent, and the path before smoothing (None where a planner has none)."""

    samples: prm.Samples | None = None
    roadmap: prm.Roadmap | None = None
    trees: tuple[tuple[NDArray[np.float64], NDArray[np.intp]], ...] | None = None
    potential_field: potential.PotentialField | None = None
    trajectory: NDArray[np.float64] | None = None
    raw_path: NDArray[np.float64] | None = None


@dataclass
class Plan:
    """A planner's output: the path (empty if none), its measures, why it failed and what to change, and its
    figure."""

    path: NDArray[np.float64]
    metrics: PlannerMetrics
    failure: str | None = None
    hint: str | None = None
    figure: Figure = field(default_factory=lambda: Figure())


@dataclass(frozen=True)
class WaypointsConfig:
    """Hand-placed waypoint sets between start and goal; the run reports each one's length and validity."""

    sets: tuple[tuple[Vec2, ...], ...] = field(metadata={"min_len": 1, "min": -1e4, "max": 1e4, "unit": "m"})


@dataclass(frozen=True)
class PotentialConfig:
    """Potential-field gains and limits (dezniro.plan.potential)."""

    variant: potential.Variant
    k_att: float = field(metadata={"gt": 0.0, "max": 1e6, "unit": "1"})
    k_rep: float = field(metadata={"min": 0.0, "max": 1e6, "unit": "m (the 1/d law) or m² (1/d²)"})
    step_m: float = field(default=0.05, metadata={"gt": 0.0, "max": 10.0, "unit": "m"})
    max_steps: int = field(default=5000, metadata={"min": 1, "max": 1_000_000})
    influence_m: float = field(default=2.0, metadata={"gt": 0.0, "max": 100.0, "unit": "m"})
    goal_tolerance_m: float = field(default=0.2, metadata={"gt": 0.0, "max": 5.0, "unit": "m"})
    stall_window: int = field(default=40, metadata={"min": 2, "max": 1_000_000})
    stall_distance_m: float = field(default=0.1, metadata={"gt": 0.0, "max": 100.0, "unit": "m"})
    attraction: potential.Attraction = "constant"


@dataclass(frozen=True)
class PrmConfig:
    """PRM: samples drawn (pairs, for Gaussian sampling), edge length range [m], and when edges are checked:
    ``checked`` (the lab's: every edge when the roadmap is built, Dijkstra as the lab writes it) or ``lazy``
    (Bohlin & Kavraki's Lazy PRM: only the edges a shortest path uses, with scipy's Dijkstra)."""

    samples: int = field(metadata={"min": 1, "max": 200_000})
    min_dist_m: float = field(metadata={"min": 0.0, "max": 100.0, "unit": "m"})
    max_dist_m: float = field(metadata={"gt": 0.0, "max": 100.0, "unit": "m"})
    sampling: prm.Sampling = "uniform"
    gaussian_sigma_m: float = field(default=0.5, metadata={"gt": 0.0, "max": 100.0, "unit": "m"})
    edges: Literal["checked", "lazy"] = "checked"
    # Obstacle-based sampling: how a draw inside an obstacle is pushed out (along a random direction).
    obstacle_step_m: float = field(default=0.0625, metadata={"gt": 0.0, "max": 10.0, "unit": "m"})
    obstacle_max_m: float = field(default=3.0, metadata={"gt": 0.0, "max": 100.0, "unit": "m"})
    # Resampling around isolated nodes (0: off): nodes with fewer edges than resample_degree get
    # resample_count more draws within resample_radius_m, and the roadmap is built again with them.
    resample_degree: int = field(default=0, metadata={"min": 0, "max": 1000})
    resample_count: int = field(default=10, metadata={"min": 1, "max": 10_000})
    resample_radius_m: float = field(default=1.5, metadata={"gt": 0.0, "max": 100.0, "unit": "m"})
    # Goals beyond [query] goal_m that the same roadmap answers from the same start (the lab's proposal: one
    # roadmap, many queries, one search from the start for all of them).
    more_goals_m: tuple[tuple[float, float], ...] = field(
        default=(), metadata={"min": -1e4, "max": 1e4, "unit": "m", "max_len": 10_000})

    def check(self) -> tuple[str, str] | None:
        """min_dist must not exceed max_dist; more goals need the built roadmap."""
        if self.min_dist_m > self.max_dist_m:
            return "min_dist_m", f"expected at most max_dist_m = {self.max_dist_m:g} m, got {self.min_dist_m:g}"
        if self.more_goals_m and self.edges == "lazy":
            return "more_goals_m", "expected edges = \"checked\": a lazy roadmap is checked for one query only"
        if self.resample_degree and self.edges == "lazy":
            return "resample_degree", "expected edges = \"checked\": a lazy roadmap has no degrees until searched"
        return None


@dataclass(frozen=True)
class RrtConfig:
    """RRT-Connect step [m] and iteration limit."""

    step_m: float = field(default=1.0, metadata={"gt": 0.0, "max": 100.0, "unit": "m"})
    max_iterations: int = field(default=5000, metadata={"min": 1, "max": 1_000_000})


@dataclass(frozen=True)
class ReferenceConfig:
    """The near-optimal reference path (dezniro.plan.reference) as a planner: nothing to set."""


@dataclass(frozen=True)
class PathFileConfig:
    """A path read from a CSV file with a header ``x_m,y_m`` (the ``path.csv`` a plan run writes), absolute or
    relative to the current folder; it must run from the query's start to its goal."""

    file: str


Start = NDArray[np.float64]
PlanFn = Callable[[Any, Space, Start, Start, float, np.random.Generator], Plan]


def plan_waypoints(c: WaypointsConfig, space: Space, start: Start, goal: Start, res: float,
                   rng: np.random.Generator) -> Plan:
    """The shortest collision-free waypoint set, each set's length and validity measured."""
    sets: dict[str, WaypointSetMetrics] = {}
    best: NDArray[np.float64] | None = None
    for i, points in enumerate(c.sets, start=1):
        path = np.vstack([start, np.array(points, dtype=float).reshape(-1, 2), goal])
        valid = bool(space.checker.segments_free(path[:-1], path[1:], res).all())
        sets[str(i)] = WaypointSetMetrics(path_length(path), valid)
        if valid and (best is None or path_length(path) < path_length(best)):
            best = path
    if best is None:
        return Plan(np.zeros((0, 2)), WaypointsMetrics(sets), "no waypoint set is collision-free in the C-space",
                    "move the waypoints away from the dilated obstacles")
    return Plan(best, WaypointsMetrics(sets))


def plan_potential(c: PotentialConfig, space: Space, start: Start, goal: Start, res: float,
                   rng: np.random.Generator) -> Plan:
    """Descend the potential field from start; a stall, collision or step limit is a failure with where."""
    params = potential.FieldParams(c.k_att, c.k_rep, c.variant, c.step_m, c.max_steps, c.influence_m,
                                   c.goal_tolerance_m, c.stall_window, c.stall_distance_m, c.attraction)
    fieldmap = potential.PotentialField(space.cspace, goal, params)
    trajectory, outcome = fieldmap.descend(start)
    if outcome == "goal":  # the field steps on the pixel C-space: its path checked as every other planner's
        path = np.vstack([trajectory, goal])
        blocked = np.flatnonzero(~space.checker.segments_free(path[:-1], path[1:], res))
        if blocked.size:
            trajectory, outcome = trajectory[: blocked[0] + 1], "collision"
    end = trajectory[-1]
    metrics = PotentialMetrics(len(trajectory) - 1, float(end[0]), float(end[1]), outcome)
    figure = Figure(potential_field=fieldmap, trajectory=trajectory)
    if outcome != "goal":
        what = {"stalled": "stalled in a local minimum", "collision": "ran into an obstacle",
                "step_limit": "ran out of steps"}[outcome]
        return Plan(np.zeros((0, 2)), metrics, f"the potential field {what} at ({end[0]:.2f}, {end[1]:.2f}) m",
                    "change k_rep or influence_m, or use a sampling planner", figure=figure)
    return Plan(np.vstack([trajectory, goal]), metrics, figure=figure)


def plan_prm(c: PrmConfig, space: Space, start: Start, goal: Start, res: float,
             rng: np.random.Generator) -> Plan:
    """Sample, build the roadmap, query it with Dijkstra."""
    checker = space.checker
    if c.sampling == "uniform":
        samples = prm.sample_uniform(checker, c.samples, rng)
    elif c.sampling == "gaussian":
        samples = prm.sample_gaussian(checker, c.samples, c.gaussian_sigma_m, rng)
    else:
        samples = prm.sample_obstacle(checker, c.samples, c.obstacle_step_m, c.obstacle_max_m, rng)
    drawn = c.samples * (2 if c.sampling == "gaussian" else 1)
    if c.edges == "lazy":
        lazy = prm.lazy_query(checker, samples.accepted, start, goal, c.min_dist_m, c.max_dist_m, res)
        path = lazy.path
        checked_free = lazy.edges[lazy.status == 1]
        # What the figure shows: the nodes and the edges the query checked and found free.
        roadmap = prm.Roadmap(lazy.nodes, checked_free, np.linalg.norm(
            lazy.nodes[checked_free[:, 0]] - lazy.nodes[checked_free[:, 1]], axis=1), c.min_dist_m, c.max_dist_m, res)
        metrics = PrmMetrics(drawn, len(samples.accepted), len(samples.accepted), len(lazy.edges),
                             LazyMetrics(int(np.count_nonzero(lazy.status)), lazy.searches))
    else:
        roadmap = prm.build_roadmap(checker, samples.accepted, c.min_dist_m, c.max_dist_m, res)
        resampling = None
        if c.resample_degree:
            lonely = prm.isolated(roadmap, c.resample_degree)
            more = prm.resample_around(checker, roadmap.nodes[lonely], c.resample_count, c.resample_radius_m, rng)
            samples = prm.Samples(np.concatenate([samples.accepted, more.accepted]),
                                  np.concatenate([samples.rejected, more.rejected]))
            roadmap = prm.build_roadmap(checker, samples.accepted, c.min_dist_m, c.max_dist_m, res)
            resampling = ResampleMetrics(len(lonely), len(prm.isolated(roadmap, c.resample_degree)),
                                         len(more.accepted))
        t0 = time.perf_counter()  # the query alone: the roadmap is the multi-query planner's shared part
        path = prm.query(roadmap, checker, start, goal).path
        first_s = time.perf_counter() - t0
        many = more_goals(c, roadmap, checker, start, first_s) if c.more_goals_m else None
        metrics = PrmMetrics(drawn, len(samples.accepted), len(roadmap.nodes), len(roadmap.edges), many=many,
                             resampling=resampling)
    figure = Figure(samples=samples, roadmap=roadmap)
    if not len(path):
        return Plan(np.zeros((0, 2)), metrics, "the roadmap does not connect start and goal",
                    "draw more samples or raise max_dist_m", figure=figure)
    return Plan(path, metrics, figure=figure)


def more_goals(c: PrmConfig, roadmap: prm.Roadmap, checker: Checker, start: Start,
               first_s: float) -> MoreGoalsMetrics:
    """The roadmap of the first query searched once more, from the start to every node, then asked for each
    further goal; the times of both [s]."""
    t0 = time.perf_counter()
    tree = prm.StartTree(roadmap, checker, np.asarray(start, dtype=float))
    t1 = time.perf_counter()
    lengths = [tree.path(np.asarray(g, dtype=float))[1] for g in c.more_goals_m]
    t2 = time.perf_counter()
    return MoreGoalsMetrics(
        more_goals=len(lengths), more_goals_found=sum(math.isfinite(x) for x in lengths),
        first_query_wall_s=first_s, start_tree_wall_s=t1 - t0, per_goal_wall_s=(t2 - t1) / len(lengths),
        goal={str(i): GoalMetrics(x if math.isfinite(x) else None) for i, x in enumerate(lengths, start=1)})


def plan_rrt(c: RrtConfig, space: Space, start: Start, goal: Start, res: float,
             rng: np.random.Generator) -> Plan:
    """Grow two trees until they meet."""
    out = rrt.rrt_connect(space.checker, start, goal, c.step_m, c.max_iterations, res, rng)
    metrics = RrtMetrics(out.iterations, int(sum(len(t[0]) for t in out.trees)))
    figure = Figure(trees=out.trees)
    if not len(out.path):
        return Plan(np.zeros((0, 2)), metrics, "the two trees did not meet",
                    "raise rrt.max_iterations or rrt.step_m", figure=figure)
    return Plan(out.path, metrics, figure=figure)


def plan_reference(c: ReferenceConfig, space: Space, start: Start, goal: Start, res: float,
                   rng: np.random.Generator) -> Plan:
    """The reference's grid search and shortcutting: the shortest path we know how to find."""
    path = reference_path(space.cspace, space.checker, start, goal, res)
    if not len(path):
        return Plan(np.zeros((0, 2)), NoPlannerMetrics(), "the goal cannot be reached from the start in the C-space",
                    "free a passage in the map or narrow the robot")
    return Plan(path, NoPlannerMetrics())


def plan_from_file(c: PathFileConfig, space: Space, start: Start, goal: Start, res: float,
                   rng: np.random.Generator) -> Plan:
    """The file's path as it is (read and checked when the scenario is validated: ``read_path_csv``)."""
    path = read_path_csv(Path(c.file))
    valid = bool(space.checker.segments_free(path[:-1], path[1:], res).all())
    if not valid:
        return Plan(np.zeros((0, 2)), PathFileMetrics(False), "the file's path crosses the obstacles",
                    "plan it again on this map and robot, or use another planner")
    return Plan(path, PathFileMetrics(True))


def read_path_csv(path_file: Path) -> NDArray[np.float64]:
    """A path from ``x_m,y_m`` rows.

    Raises:
        ValueError: the file cannot be read, has another header, fewer than two points or a non-finite one.
    """
    try:
        lines = path_file.read_text().strip().splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"cannot read {path_file}: {getattr(err, 'strerror', None) or err}") from None
    if not lines or lines[0].replace(" ", "") != "x_m,y_m":
        raise ValueError(f"{path_file}: expected a CSV file with the header 'x_m,y_m'")
    try:
        path = np.array([[float(v) for v in line.split(",")] for line in lines[1:]], dtype=float).reshape(-1, 2)
    except ValueError:
        raise ValueError(f"{path_file}: expected two numbers [m] per row after the header") from None
    if len(path) < 2 or not np.isfinite(path).all():
        raise ValueError(f"{path_file}: expected at least two finite points, got {len(path)}")
    return path


@dataclass(frozen=True)
class PlannerKind:
    """A planner: the scenario section holding its configuration, the call, and its own metrics' record; a
    planner with nothing to set has a ``default`` configuration and needs no section."""

    section: str
    plan: PlanFn
    metrics: type[MetricsRecord]
    default: Any = None


PLANNERS: dict[str, PlannerKind] = {
    "waypoints": PlannerKind("waypoints", plan_waypoints, WaypointsMetrics),
    "potential": PlannerKind("potential", plan_potential, PotentialMetrics),
    "prm": PlannerKind("prm", plan_prm, PrmMetrics),
    "rrt-connect": PlannerKind("rrt", plan_rrt, RrtMetrics),
    "reference": PlannerKind("reference", plan_reference, NoPlannerMetrics, default=ReferenceConfig()),
    "path": PlannerKind("path", plan_from_file, PathFileMetrics),
}
