"""The interaction lab's world: the table scene (``assets/scenes/table.xml``), DE NIRO fixed in front of it,
and the scenario's objects."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco

from dezniro.paths import ASSETS_DIR
from dezniro.robots import denir
from dezniro.scenes.objects import ObjectsConfig, add_objects
from dezniro.sim.episode import WorldChange

TABLE_TOP_Z_M = 0.775  # from the lab sheet
TABLE_FILE = ASSETS_DIR / "scenes" / "table.xml"
SUPPORT_GEOM = "table_top"
FLOOR_GEOM = "floor"


@dataclass
class World:
    """A built world: its spec (uncompiled), the robot's actuator groups, and the world's timed changes."""

    spec: mujoco.MjSpec
    groups: dict[str, tuple[str, ...]]
    changes: list[WorldChange] = field(default_factory=list)


def build(robot: denir.DenirConfig, objects: ObjectsConfig) -> World:
    """The table scene with DE NIRO (its base fixed) and the objects."""
    spec = mujoco.MjSpec.from_file(str(TABLE_FILE))
    groups = denir.attach(spec, "denir", robot)
    changes = add_objects(spec, objects)
    return World(spec, groups, changes)
