"""The interaction lab's world: the table scene (``assets/scenes/table.xml``), DE NIRO fixed in front of it,
and the scenario's objects."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco

from dezniro.names import subtree_geoms
from dezniro.paths import ASSETS_DIR
from dezniro.robots import denir
from dezniro.scenes.objects import ObjectsConfig, add_objects
from dezniro.sim.episode import WorldChange

TABLE_FILE = ASSETS_DIR / "scenes" / "table.xml"
SUPPORT_GEOM = "table_top"
FLOOR_GEOM = "floor"


@dataclass
class World:
    """A built world: its spec (uncompiled), the robot's actuator groups, and the world's timed changes."""

    spec: mujoco.MjSpec
    groups: dict[str, tuple[str, ...]]
    changes: list[WorldChange] = field(default_factory=list)


def arm_contact_pairs(model: mujoco.MjModel) -> dict[str, tuple[list[int], list[int]]]:
    """The contacts every table task counts: ``arm_arm`` (the two arms' geoms) and ``arm_table``."""
    arms = {side: subtree_geoms(model, f"{side}/s0") for side in denir.ARMS}
    return {"arm_arm": (arms["left"], arms["right"]),
            "arm_table": (arms["left"] + arms["right"], [model.geom(SUPPORT_GEOM).id])}


def top_footprint() -> tuple[tuple[float, float], ...]:
    """The table top's corners on the floor, in the table scene's frame, counter-clockwise [m] (from the file)."""
    spec = mujoco.MjSpec.from_file(str(TABLE_FILE))
    body, top = spec.body("table"), spec.geom(SUPPORT_GEOM)
    cx, cy = body.pos[0] + top.pos[0], body.pos[1] + top.pos[1]
    hx, hy = top.size[0], top.size[1]
    return tuple((float(cx + sx * hx), float(cy + sy * hy)) for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1)))


def build(robot: denir.DenirConfig, objects: ObjectsConfig) -> World:
    """The table scene with DE NIRO (its base fixed) and the objects."""
    spec = mujoco.MjSpec.from_file(str(TABLE_FILE))
    groups = denir.attach(spec, "denir", robot)
    changes = add_objects(spec, objects)
    return World(spec, groups, changes)
