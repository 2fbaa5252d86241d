"""OMPL's planners on the planning lab's map, start and goal, for `make bench` (optional).

Run in its own process by scripts/bench.py, so that OMPL's Python bindings (and their exit-time messages)
stay out of the main benchmark. Prints one JSON object. Validity is the lab's pixel C-space grid lookup,
checked at one pixel along motions (the check OMPL's users would write; ours is stricter, the exact disc).

Rows: PRM and RRTConnect to their first solution (RRTConnect also with OMPL's path simplifier); and the time
to a path within 2 % of the optimum (argv[1], metres, on this C-space) for PRM, PRM* and BIT*: each is given
the optimum · 1.02 as its cost threshold, so it stops as soon as it has such a path (10 s at most).
"""

from __future__ import annotations

import json
import statistics
import sys
import time

import dezniro  # noqa: F401
from dezniro.plan.grid import dilate, load_map
from dezniro.tasks import load
from dezniro.tasks.plan import map_path

RUNS = 5
BUDGET_S = 10.0


def main() -> int:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_ERROR)
    optimum = float(sys.argv[1]) if len(sys.argv) > 1 else float("nan")
    p = load("plan-prm").params
    grid = load_map(map_path(p.map), p.map.resolution_m_per_px, p.map.origin_m)
    cspace = dilate(grid, p.robot.footprint, p.robot.width_m)
    x0, x1, y0, y1 = cspace.extent_m
    occ, res, ny, nx = cspace.occupied, cspace.resolution_m, *cspace.shape

    def valid(state: object) -> bool:
        ix = int((state[0] - x0) // res)  # type: ignore[index]
        iy = int((state[1] - y0) // res)  # type: ignore[index]
        return 0 <= ix < nx and 0 <= iy < ny and not occ[iy, ix]

    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, x0)
    bounds.setHigh(0, x1)
    bounds.setLow(1, y0)
    bounds.setHigh(1, y1)
    space.setBounds(bounds)

    def run(name: str, threshold: float | None, simplify: bool) -> tuple[float, float]:
        si = ob.SpaceInformation(space)
        si.setStateValidityChecker(valid)
        si.setStateValidityCheckingResolution(p.planner.edge_resolution_m / space.getMaximumExtent())
        si.setup()
        ss = og.SimpleSetup(si)
        start, goal = si.allocState(), si.allocState()
        start[0], start[1] = p.query.start_m
        goal[0], goal[1] = p.query.goal_m
        ss.setStartAndGoalStates(start, goal)
        if threshold is not None:
            objective = ob.PathLengthOptimizationObjective(si)
            objective.setCostThreshold(ob.Cost(threshold))
            ss.setOptimizationObjective(objective)
        planner = getattr(og, name)(si)
        ss.setPlanner(planner)
        ss.setup()
        ranges[name] = planner.getRange() if hasattr(planner, "getRange") else float("nan")
        t0 = time.perf_counter()
        solved = ss.solve(BUDGET_S)
        if solved and simplify:
            ss.simplifySolution()
        wall = time.perf_counter() - t0
        return wall, (ss.getSolutionPath().length() if solved else float("nan"))

    out: dict[str, dict[str, float]] = {}
    ranges: dict[str, float] = {}
    rows = [("PRM", "PRM", None, False), ("RRTConnect", "RRTConnect", None, False),
            ("RRTConnect+simplify", "RRTConnect", None, True)]
    if optimum == optimum:  # not NaN
        rows += [(f"{name} to 2 %", name, 1.02 * optimum, False) for name in ("PRM", "PRMstar", "BITstar")]
    for label, name, threshold, simplify in rows:
        times, lengths = zip(*(run(name, threshold, simplify) for _ in range(RUNS)))
        out[label] = {"solve_s": statistics.median(times), "length_m": statistics.median(lengths)}
        if ranges.get(name, float("nan")) == ranges.get(name, float("nan")):  # a planner with a range
            out[label]["range_m"] = ranges[name]
        if threshold is not None:
            out[label]["within_2pct"] = sum(length <= threshold for length in lengths) / RUNS
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
