"""The one collision scheme of every model (documented in assets/README.md).

Each collision geom belongs to one class, its ``contype`` bit, and collides with the classes in its
``conaffinity`` mask. MuJoCo makes a contact when ``contype_a & conaffinity_b or contype_b & conaffinity_a``,
so symmetric masks give this table:

============  ========  ===========  =====================================
class         contype   conaffinity  collides with
============  ========  ===========  =====================================
world         1         6            robot, object (never itself: static)
robot         2         7            world, robot (arm against arm), object
object        4         7            world, robot, object
============  ========  ===========  =====================================

Visual geoms have contype = conaffinity = 0 (group 2); collision geoms are group 3.
"""

from __future__ import annotations

from typing import Literal

import mujoco

WORLD, ROBOT, OBJECT = 1, 2, 4
AFFINITY = {WORLD: ROBOT | OBJECT, ROBOT: WORLD | ROBOT | OBJECT, OBJECT: WORLD | ROBOT | OBJECT}
CollisionClass = Literal["world", "robot", "object"]
BITS: dict[CollisionClass, int] = {"world": WORLD, "robot": ROBOT, "object": OBJECT}
COLLISION_GROUP = 3


def set_class(geom: mujoco.MjsGeom, cls: CollisionClass) -> None:
    """Make a geom a collision geom of a class of the scheme."""
    geom.contype = BITS[cls]
    geom.conaffinity = AFFINITY[BITS[cls]]
    geom.group = COLLISION_GROUP


def follows_scheme(contype: int, conaffinity: int) -> bool:
    """Whether a compiled geom's bits are those of one class of the scheme (or of a visual geom)."""
    if contype == 0 and conaffinity == 0:
        return True
    return contype in AFFINITY and AFFINITY[contype] == conaffinity
