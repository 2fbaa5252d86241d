"""Objects from the scenario file, built into the world with MjSpec: bricks, walls, sponges, spheres.

Each kind is a list in the file (``[[bricks]]``, ``[[walls]]``, ``[[sponges]]``, ``[[spheres]]``); repeated
objects (a wall's bricks) are built by a loop, never copied XML. Bricks and sponges are free bodies whose
start pose the episode sets at reset (a seed perturbs it); wall bricks are free bodies that start at rest in
their course; a sphere is a fixed obstacle (a mocap body) that the episode moves into place at ``appear_s``.
Masses and inertias are stated (a box's inertia from its size and mass). Collision class: ``object``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.kinematics.pose2 import Pose2
from dezniro.robots.collision import set_class
from dezniro.sim.episode import WorldChange

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
RGBA = tuple[float, float, float, float]
BRICK_RGBA: RGBA = (0.85, 0.55, 0.2, 1.0)
SPONGE_RGBA: RGBA = (0.95, 0.85, 0.1, 1.0)
SPHERE_RGBA: RGBA = (0.9, 0.1, 0.1, 0.8)
TABLE_TOP_Z_M = 0.775  # from the lab sheet: where objects stand unless the file says otherwise
PARKED_Z_M = 50.0  # a sphere waits this far above its place until it appears (out of reach and of view)


@dataclass(frozen=True)
class BrickConfig:
    """A brick standing on its end (long axis ``size_m[2]`` vertical) at ``xy_m`` on ``z_m``, yawed ``yaw_deg``;
    seeds other than 0 perturb its start uniformly within ±``perturb_xy_m`` and ±``perturb_yaw_deg``."""

    name: str
    xy_m: Vec2 = field(metadata={"min": -5.0, "max": 5.0, "unit": "m"})
    z_m: float = field(default=TABLE_TOP_Z_M, metadata={"min": 0.0, "max": 3.0, "unit": "m"})  # the surface it stands on
    yaw_deg: float = field(default=0.0, metadata={"min": -180.0, "max": 180.0, "unit": "deg"})
    size_m: Vec3 = field(default=(0.09, 0.06, 0.25), metadata={"min": 0.01, "max": 1.0, "unit": "m"})
    mass_kg: float = field(default=0.5, metadata={"gt": 0.0, "max": 50.0, "unit": "kg"})
    friction: float = field(default=1.0, metadata={"min": 0.0, "max": 5.0, "unit": "1"})
    perturb_xy_m: float = field(default=0.0, metadata={"min": 0.0, "max": 0.05, "unit": "m"})
    perturb_yaw_deg: float = field(default=0.0, metadata={"min": 0.0, "max": 45.0, "unit": "deg"})


@dataclass(frozen=True)
class WallConfig:
    """A wall of ``rows`` courses of ``columns`` bricks in running bond: every other course is shifted by half a
    brick, with a half brick at each end. ``origin_m`` is the centre of the bottom course's underside; the wall
    runs along ``yaw_deg`` (0: along x). Bricks lie on their long side (``brick_size_m`` = length, depth,
    height), ``gap_m`` apart along the course (a dry joint: bricks that touch at zero distance push their
    neighbours sideways as they settle into the soft contacts)."""

    name: str
    origin_m: Vec3 = field(metadata={"min": -5.0, "max": 5.0, "unit": "m"})
    rows: int = field(metadata={"min": 1, "max": 20})
    columns: int = field(metadata={"min": 1, "max": 20})
    brick_size_m: Vec3 = field(default=(0.1, 0.05, 0.05), metadata={"min": 0.01, "max": 1.0, "unit": "m"})
    mass_kg: float = field(default=0.1, metadata={"gt": 0.0, "max": 20.0, "unit": "kg"})
    friction: float = field(default=0.8, metadata={"min": 0.0, "max": 5.0, "unit": "1"})
    yaw_deg: float = field(default=0.0, metadata={"min": -180.0, "max": 180.0, "unit": "deg"})
    gap_m: float = field(default=0.001, metadata={"min": 0.0, "max": 0.02, "unit": "m"})  # the head joint

    def check(self) -> tuple[str, str] | None:
        """A joint narrower than a brick."""
        if self.gap_m >= self.brick_size_m[0] / 2:
            return "gap_m", f"expected less than half a brick ({self.brick_size_m[0] / 2:g} m), got {self.gap_m:g}"
        return None


@dataclass(frozen=True)
class SpongeConfig:
    """A soft sponge (compliant contact: MuJoCo's soft constraint with a long time constant and a wide
    impedance ramp, so it sinks a few millimetres under a 15 N press) lying at ``xy_m`` on ``z_m``."""

    name: str
    xy_m: Vec2 = field(metadata={"min": -5.0, "max": 5.0, "unit": "m"})
    z_m: float = field(default=TABLE_TOP_Z_M, metadata={"min": 0.0, "max": 3.0, "unit": "m"})
    size_m: Vec3 = field(default=(0.10, 0.07, 0.04), metadata={"min": 0.01, "max": 0.5, "unit": "m"})
    mass_kg: float = field(default=0.05, metadata={"gt": 0.0, "max": 2.0, "unit": "kg"})
    friction: float = field(default=1.0, metadata={"min": 0.0, "max": 5.0, "unit": "1"})
    softness_s: float = field(default=0.03, metadata={"min": 0.004, "max": 0.5, "unit": "s"})  # solref timeconst


@dataclass(frozen=True)
class SphereConfig:
    """A fixed spherical obstacle at ``pos_m`` that appears at ``appear_s`` (0: there from the start)."""

    name: str
    pos_m: Vec3 = field(metadata={"min": -5.0, "max": 5.0, "unit": "m"})
    radius_m: float = field(default=0.05, metadata={"gt": 0.0, "max": 1.0, "unit": "m"})
    appear_s: float = field(default=0.0, metadata={"min": 0.0, "max": 3600.0, "unit": "s"})


@dataclass(frozen=True)
class ObjectsConfig:
    """Everything on the table (or the floor) that the scenario lists."""

    bricks: tuple[BrickConfig, ...] = ()
    walls: tuple[WallConfig, ...] = ()
    sponges: tuple[SpongeConfig, ...] = ()
    spheres: tuple[SphereConfig, ...] = ()

    def names(self) -> list[str]:
        """Every object's name as the file gives it (a wall's bricks are then ``<wall>/r<row>c<col>``)."""
        kinds: tuple[tuple[BrickConfig | WallConfig | SpongeConfig | SphereConfig, ...], ...] = (
            self.bricks, self.walls, self.sponges, self.spheres)
        return [o.name for kind in kinds for o in kind]


def box_inertia(mass_kg: float, size_m: Vec3) -> list[float]:
    """The principal moments [kg·m²] of a uniform box with full side lengths ``size_m``."""
    a, b, c = size_m
    return [mass_kg * (b * b + c * c) / 12, mass_kg * (a * a + c * c) / 12, mass_kg * (a * a + b * b) / 12]


def _box_body(spec: mujoco.MjSpec, name: str, size: Vec3, mass: float, friction: float, rgba: RGBA,
              pos: Vec3, yaw: float) -> mujoco.MjsBody:
    body = spec.worldbody.add_body(name=name, pos=list(pos), quat=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    body.add_freejoint(name=name)
    body.explicitinertial = True
    body.mass = mass
    body.ipos = [0.0, 0.0, 0.0]  # a uniform box: its centre of mass is its centre
    body.iquat = [1.0, 0.0, 0.0, 0.0]
    body.inertia = box_inertia(mass, size)
    geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=[s / 2 for s in size], rgba=list(rgba),
                         friction=[friction, 0.01, 0.001], condim=4)
    set_class(geom, "object")
    geom.group = 1  # drawn by default (group 3 collision geoms are hidden in the viewer)
    body.add_site(name=name, size=[0.005, 0.005, 0.005])
    return body


def wall_bricks(w: WallConfig) -> list[tuple[str, Vec3, Vec3]]:
    """Every brick of a wall: (name, centre [m], size [m]) in running bond."""
    length, depth, height = w.brick_size_m
    yaw = math.radians(w.yaw_deg)
    along = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    origin = np.asarray(w.origin_m, dtype=float)
    gap = w.gap_m
    total = w.columns * length
    out = []
    for r in range(w.rows):
        z = (r + 0.5) * height
        # (centre, length) of each slot along the wall; a brick fills its slot less the joint
        if r % 2 == 0:
            slots = [(-total / 2 + (c + 0.5) * length, length) for c in range(w.columns)]
        else:  # shifted by half a brick: a half brick at each end
            slots = [(-total / 2 + length / 4, length / 2)]
            slots += [(-total / 2 + length / 2 + (c + 0.5) * length, length) for c in range(w.columns - 1)]
            slots += [(total / 2 - length / 4, length / 2)]
        pieces = [(centre, slot - gap) for centre, slot in slots]
        for c, (s, piece) in enumerate(pieces):
            centre = origin + along * s + np.array([0.0, 0.0, z])
            out.append((f"{w.name}/r{r}c{c}", (float(centre[0]), float(centre[1]), float(centre[2])),
                        (piece, depth, height)))
    return out


def add_objects(spec: mujoco.MjSpec, objects: ObjectsConfig) -> list[WorldChange]:
    """Build every object into the world's spec; returns the world changes (spheres appearing)."""
    for b in objects.bricks:
        _box_body(spec, b.name, b.size_m, b.mass_kg, b.friction, BRICK_RGBA,
                  (b.xy_m[0], b.xy_m[1], b.z_m + b.size_m[2] / 2), math.radians(b.yaw_deg))
    for w in objects.walls:
        yaw = math.radians(w.yaw_deg)
        for name, centre, size in wall_bricks(w):
            mass = w.mass_kg * size[0] / (w.brick_size_m[0] - w.gap_m)
            _box_body(spec, name, size, mass, w.friction, BRICK_RGBA, centre, yaw)
    for s in objects.sponges:
        body = _box_body(spec, s.name, s.size_m, s.mass_kg, s.friction, SPONGE_RGBA,
                         (s.xy_m[0], s.xy_m[1], s.z_m + s.size_m[2] / 2), 0.0)
        geom = body.geoms[0]
        geom.solref = [s.softness_s, 1.0]
        geom.solimp = [0.5, 0.95, 0.01, 0.5, 2.0]
        geom.priority = 1  # its softness and friction win over the table's; against the pads (also 1) they mix:
        geom.solmix = 0.001  # friction the larger (the pads' rubber), stiffness nearly all the pads' (no creep)
    changes = []
    for sp in objects.spheres:
        parked = sp.appear_s > 0
        pos = [sp.pos_m[0], sp.pos_m[1], sp.pos_m[2] + (PARKED_Z_M if parked else 0.0)]
        body = spec.worldbody.add_body(name=sp.name, pos=pos, mocap=True)
        geom = body.add_geom(name=sp.name, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[sp.radius_m, 0, 0],
                             rgba=list(SPHERE_RGBA))
        set_class(geom, "object")
        geom.group = 1
        if parked:
            changes.append(WorldChange(sp.appear_s, _mover(spec, sp)))
    return changes


def _mover(spec: mujoco.MjSpec, sp: SphereConfig) -> Callable[[mujoco.MjData], None]:
    name, target = sp.name, np.asarray(sp.pos_m, dtype=float)

    def move(data: mujoco.MjData) -> None:
        data.mocap_pos[data.model.body(name).mocapid[0]] = target

    return move


@dataclass(frozen=True)
class FreeStarts:
    """Where the free objects (bricks, sponges) start: each one's qpos address and its file entry, and the pose
    of the frame their file poses are in (None: the world's; a table placed in the arena: the table's)."""

    placed: tuple[tuple[int, BrickConfig | SpongeConfig], ...]
    frame: Pose2 | None = None

    @classmethod
    def of(cls, model: mujoco.MjModel, objects: Sequence[BrickConfig | SpongeConfig],
           frame: Pose2 | None = None) -> FreeStarts:
        """The objects' free joints in ``model`` (named as the objects)."""
        return cls(tuple((int(model.jnt_qposadr[model.joint(o.name).id]), o) for o in objects), frame)

    def apply(self, data: mujoco.MjData, seed: int) -> None:
        """Put every object at its start pose for ``seed`` (``start_pose``)."""
        for a, obj in self.placed:
            pos, quat = start_pose(obj, seed)
            if self.frame is not None:
                turned = np.zeros(4)
                mujoco.mju_mulQuat(turned, np.array(self.frame.quat()), quat)
                pos, quat = self.frame.apply(pos), turned
            data.qpos[a:a + 3], data.qpos[a + 3:a + 7] = pos, quat


def start_pose(b: BrickConfig | SpongeConfig, seed: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A free object's start position [m] and quaternion (w, x, y, z): its file pose, perturbed by the seed
    (seed 0: unperturbed)."""
    height = b.size_m[2]
    x, y = b.xy_m
    yaw = math.radians(getattr(b, "yaw_deg", 0.0))
    perturb_xy, perturb_yaw = getattr(b, "perturb_xy_m", 0.0), getattr(b, "perturb_yaw_deg", 0.0)
    if seed != 0 and (perturb_xy > 0 or perturb_yaw > 0):
        rng = np.random.default_rng(seed)
        dx, dy = rng.uniform(-perturb_xy, perturb_xy, 2)
        x, y = x + float(dx), y + float(dy)
        yaw += math.radians(float(rng.uniform(-perturb_yaw, perturb_yaw)))
    return (np.array([x, y, b.z_m + height / 2]),
            np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]))
