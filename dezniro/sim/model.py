"""Build the MuJoCo model a scenario asks for: load an asset's scene, apply the scenario's edits with MjSpec."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import mujoco

from dezniro.errors import ModelError
from dezniro.paths import ASSETS_DIR

_KIND_NAMES = {
    mujoco.mjtObj.mjOBJ_BODY: "body",
    mujoco.mjtObj.mjOBJ_SITE: "site",
    mujoco.mjtObj.mjOBJ_CAMERA: "camera",
    mujoco.mjtObj.mjOBJ_JOINT: "joint",
    mujoco.mjtObj.mjOBJ_ACTUATOR: "actuator",
    mujoco.mjtObj.mjOBJ_GEOM: "geom",
    mujoco.mjtObj.mjOBJ_KEY: "keyframe",
}
_COUNTS = {
    mujoco.mjtObj.mjOBJ_BODY: "nbody",
    mujoco.mjtObj.mjOBJ_SITE: "nsite",
    mujoco.mjtObj.mjOBJ_CAMERA: "ncam",
    mujoco.mjtObj.mjOBJ_JOINT: "njnt",
    mujoco.mjtObj.mjOBJ_ACTUATOR: "nu",
    mujoco.mjtObj.mjOBJ_GEOM: "ngeom",
    mujoco.mjtObj.mjOBJ_KEY: "nkey",
}


@dataclass(frozen=True)
class ModelConfig:
    """Which scene to load and what to change in it.

    ``scene`` is a path relative to ``assets/``. ``body_mass_kg`` sets a body's mass, scaling its inertia by
    the same factor (same shape, uniform density), e.g. the model lab's 30 kg payload on ``ee``.
    """

    scene: str
    body_mass_kg: dict[str, float] = field(default_factory=dict, metadata={"gt": 0.0, "unit": "kg"})


def names(model: mujoco.MjModel, kind: mujoco.mjtObj) -> list[str]:
    """Every name of one kind of object in the model, in id order."""
    count = getattr(model, _COUNTS[kind])
    return [mujoco.mj_id2name(model, kind, i) or "" for i in range(count)]


def resolve(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    """The id of a named object; an unknown name raises an error listing the valid ones."""
    idx = mujoco.mj_name2id(model, kind, name)
    if idx < 0:
        valid = ", ".join(n for n in names(model, kind) if n)
        raise ModelError(f"no {_KIND_NAMES[kind]} named '{name}' in the model; valid: {valid}")
    return int(idx)


def scene_path(scene: str) -> Path:
    """The absolute path of a scene under ``assets/``; raises if it does not exist."""
    path = (ASSETS_DIR / scene).resolve()
    if not path.is_file():
        raise ModelError(f"scene '{scene}' not found under {ASSETS_DIR}")
    return path


def build_spec(config: ModelConfig) -> mujoco.MjSpec:
    """Load the scene and apply the edits; the spec is returned uncompiled."""
    path = scene_path(config.scene)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as err:
        raise ModelError(f"{path}: {err}") from err
    apply_body_masses(spec, config.body_mass_kg)
    return spec


def apply_body_masses(spec: mujoco.MjSpec, masses: Mapping[str, float]) -> None:
    """Set body masses [kg], scaling each body's inertia by the same factor."""
    for name, mass in masses.items():
        body = spec.body(name)
        if body is None:
            valid = ", ".join(b.name for b in spec.bodies if b.name and b.name != "world")
            raise ModelError(f"model.body_mass_kg: no body named '{name}'; valid: {valid}")
        if body.mass <= 0:
            raise ModelError(f"model.body_mass_kg: body '{name}' has no stated mass to scale")
        scale = mass / body.mass
        body.inertia = [v * scale for v in body.inertia]
        body.mass = mass


def compile_spec(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compile, turning MuJoCo's compiler error into a ModelError."""
    try:
        return spec.compile()
    except ValueError as err:
        raise ModelError(f"the model does not compile: {err}") from err


def subtree_geoms(model: mujoco.MjModel, body: str) -> list[int]:
    """Every collision geom (contype or conaffinity set) of a body and its descendants."""
    root = resolve(model, mujoco.mjtObj.mjOBJ_BODY, body)
    out = []
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        while b != 0 and b != root:
            b = int(model.body_parentid[b])
        if b == root and (model.geom_contype[g] or model.geom_conaffinity[g]):
            out.append(g)
    return out
