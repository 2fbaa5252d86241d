"""Load a model file from ``assets/`` and apply a scenario's edits with MjSpec (the arm tasks' ``[model]``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import mujoco

from dezniro.errors import ModelError
from dezniro.paths import ASSETS_DIR


@dataclass(frozen=True)
class ModelConfig:
    """Which scene to load and what to change in it.

    ``scene`` is a path relative to ``assets/``. ``body_mass_kg`` sets a body's mass, scaling its inertia by
    the same factor (same shape, uniform density), e.g. the model lab's 30 kg payload on ``ee``.
    """

    scene: str
    body_mass_kg: dict[str, float] = field(default_factory=dict, metadata={"min": 0.001, "max": 1000.0, "unit": "kg"})


def scene_path(scene: str) -> Path:
    """The absolute path of a scene under ``assets/``; raises if it does not exist."""
    path = (ASSETS_DIR / scene).resolve()
    if not path.is_relative_to(ASSETS_DIR.resolve()) or path.suffix != ".xml":
        raise ModelError(f"key 'model.scene': '{scene}' must be an .xml file under {ASSETS_DIR}")
    if not path.is_file():
        raise ModelError(f"key 'model.scene': '{scene}' not found under {ASSETS_DIR}")
    return path


def build_spec(config: ModelConfig) -> mujoco.MjSpec:
    """Load the scene and apply the edits; the spec is returned uncompiled."""
    path = scene_path(config.scene)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as err:
        raise ModelError(f"key 'model.scene': {path}: {err}") from err
    apply_body_masses(spec, config.body_mass_kg)
    return spec


def apply_body_masses(spec: mujoco.MjSpec, masses: Mapping[str, float]) -> None:
    """Set body masses [kg], scaling each body's inertia by the same factor."""
    for name, mass in masses.items():
        body = spec.body(name)
        if body is None:
            valid = ", ".join(b.name for b in spec.bodies if b.name and b.name != "world")
            raise ModelError(f"key 'model.body_mass_kg': no body named '{name}'; valid: {valid}")
        if body.mass <= 0:
            raise ModelError(f"key 'model.body_mass_kg': body '{name}' has no stated mass to scale")
        scale = mass / body.mass
        body.inertia = [v * scale for v in body.inertia]
        body.mass = mass


