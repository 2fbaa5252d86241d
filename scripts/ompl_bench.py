"""OMPL's PRM and RRTConnect on the planning lab's map, start and goal, for `make bench` (optional).

Run in its own process by scripts/bench.py, so that OMPL's Python bindings (and their exit-time messages)
stay out of the main benchmark. Prints one JSON object. Validity is the same C-space grid lookup ours uses,
checked at one pixel along motions.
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


def main() -> int:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_ERROR)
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
    out = {}
    for name in ("PRM", "RRTConnect"):
        times, lengths = [], []
        for _ in range(5):
            si = ob.SpaceInformation(space)
            si.setStateValidityChecker(valid)
            si.setStateValidityCheckingResolution(p.planner.edge_resolution_m / space.getMaximumExtent())
            si.setup()
            ss = og.SimpleSetup(si)
            start, goal = si.allocState(), si.allocState()
            start[0], start[1] = p.query.start_m
            goal[0], goal[1] = p.query.goal_m
            ss.setStartAndGoalStates(start, goal)
            ss.setPlanner(getattr(og, name)(si))
            ss.setup()
            t0 = time.perf_counter()
            solved = ss.solve(5.0)
            times.append(time.perf_counter() - t0)
            lengths.append(ss.getSolutionPath().length() if solved else float("nan"))
        out[name] = {"solve_s": statistics.median(times), "length_m": statistics.median(lengths)}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
