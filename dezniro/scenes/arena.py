"""Turn an occupancy map into MuJoCo walls: occupied cells merged into few rectangles, one box geom each."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.paths import ASSETS_DIR
from dezniro.plan.grid import OccupancyMap
from dezniro.robots import denir
from dezniro.robots.collision import set_class
from dezniro.scenes.table import World

WALL_HEIGHT_M = 0.6  # taller than the chassis (0.38 m), lower than the arms so the camera sees the robot
ARENA_PREFIX = "arena/"
ARENA_FILE = ASSETS_DIR / "scenes" / "arena.xml"


@dataclass(frozen=True)
class Rect:
    """Cells [ix0, ix1) x [iy0, iy1)."""

    ix0: int
    ix1: int
    iy0: int
    iy1: int


def merge_rectangles(occupied: NDArray[np.bool_]) -> list[Rect]:
    """Cover every occupied cell exactly once with axis-aligned rectangles.

    Each row is split into runs of occupied cells; a run identical to one in the row below extends that
    rectangle upwards. Exact (the union of rectangles equals the occupied set) and small for maps of
    walls and blocks.
    """
    open_rects: dict[tuple[int, int], int] = {}  # (ix0, ix1) -> iy0 of the rectangle still growing
    done: list[Rect] = []
    ny, nx = occupied.shape
    for iy in range(ny + 1):
        runs: set[tuple[int, int]] = set()
        if iy < ny:
            row = np.concatenate([[False], occupied[iy], [False]]).astype(np.int8)
            edges = np.flatnonzero(np.diff(row))
            runs = {(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])}
        for run in list(open_rects):
            if run not in runs:
                done.append(Rect(run[0], run[1], open_rects.pop(run), iy))
        for run in runs:
            open_rects.setdefault(run, iy)
    return sorted(done, key=lambda r: (r.iy0, r.ix0))


def add_arena(spec: mujoco.MjSpec, grid: OccupancyMap) -> list[str]:
    """Add one static box geom per merged rectangle to the world body; returns their names."""
    rgba = [0.35, 0.4, 0.5, 1.0]
    names = []
    res = grid.resolution_m
    for k, r in enumerate(merge_rectangles(grid.occupied)):
        x0 = grid.origin_m[0] + r.ix0 * res
        x1 = grid.origin_m[0] + r.ix1 * res
        y0 = grid.origin_m[1] + r.iy0 * res
        y1 = grid.origin_m[1] + r.iy1 * res
        name = f"{ARENA_PREFIX}wall_{k}"
        spec.worldbody.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[(x1 - x0) / 2, (y1 - y0) / 2, WALL_HEIGHT_M / 2],
            pos=[(x0 + x1) / 2, (y0 + y1) / 2, WALL_HEIGHT_M / 2],
            rgba=rgba,
        )
        set_class(spec.geom(name), "world")
        spec.geom(name).group = 1  # one geom both seen and touched
        names.append(name)
    return names


def build(grid: OccupancyMap) -> tuple[World, list[str]]:
    """The arena: floor and cameras, the map's walls, and DE NIRO with its base driving and its arms rigid in
    Baxter's tuck; returns the world and the wall geoms' names."""
    spec = mujoco.MjSpec.from_file(str(ARENA_FILE))
    groups = denir.attach(spec, "denir", denir.DenirConfig(arms="rigid", base="wheeled"))
    # Bodies without joints fused into their parents: the same rigid robot (its masses, inertias and geoms,
    # compiled into the chassis): with the rigid arms, 17 instead of 45 µs a physics step.
    spec.compiler.fusestatic = True
    walls = add_arena(spec, grid)
    return World(spec, groups), walls
