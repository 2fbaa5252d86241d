"""MuJoCo names, resolved once: an unknown name is an error that lists the valid ones (like mink's InvalidFrame)."""

from __future__ import annotations

import mujoco

from dezniro.errors import ModelError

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


def names(model: mujoco.MjModel, kind: mujoco.mjtObj) -> list[str]:
    """Every name of one kind of object in the model, in id order."""
    count = getattr(model, _COUNTS[kind])
    return [mujoco.mj_id2name(model, kind, i) or "" for i in range(count)]


def resolve(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    """The id of a named object; an unknown name raises an error listing the valid ones."""
    idx = mujoco.mj_name2id(model, kind, name)
    if idx < 0:
        valid = ", ".join(n for n in names(model, kind) if n)
        raise ModelError(f"no {_KIND_NAMES[kind]} named '{name}' in the model; "
                         + (f"valid: {valid}" if valid else f"it has no named {_KIND_NAMES[kind]}"))
    return int(idx)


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
