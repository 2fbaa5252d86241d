"""MuJoCo's physics options as a scenario sets them: the ``[physics]`` table every simulating task reads.

Each scene's MJCF holds its own defaults (``<option>`` in ``assets/scenes/table.xml``, ``arena.xml`` and
``assets/arm3/scene.xml``); a key given in the file overrides that default, a key left out keeps it. The
options are applied to the scene's ``MjSpec`` before it compiles, so ``scene.xml`` and ``scene.mjb`` of a run
hold what ran.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import mujoco

Integrator = Literal["euler", "implicit", "implicitfast", "discrete"]  # RK4 cannot be split into mj_step1/2
Cone = Literal["pyramidal", "elliptic"]
INTEGRATORS: dict[str, mujoco.mjtIntegrator] = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "discrete": mujoco.mjtIntegrator.mjINT_DISCRETE,
}
CONES: dict[str, mujoco.mjtCone] = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL,
                                    "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}


@dataclass(frozen=True)
class PhysicsConfig:
    """MuJoCo's options for the run; each left out keeps the scene's own (its MJCF ``<option>``).

    ``gravity_m_s2`` is the magnitude of gravity along −z (the interaction lab's torque tasks ran with 0.01).
    ``sleep``: MuJoCo puts bodies that have come to rest to sleep (the solver skips them) and wakes them when
    something awake touches them. ``solver_iterations`` bounds the constraint solver's iterations a step.
    """

    timestep_s: float | None = field(default=None, metadata={"gt": 0.0, "max": 0.1, "unit": "s"})
    integrator: Integrator | None = None
    cone: Cone | None = None
    gravity_m_s2: float | None = field(default=None, metadata={"min": 0.0, "max": 100.0, "unit": "m/s²"})
    sleep: bool | None = None
    solver_iterations: int | None = field(default=None, metadata={"min": 1, "max": 10_000, "unit": "iterations"})

    def apply(self, spec: mujoco.MjSpec) -> None:
        """Write the given options into ``spec`` (before it compiles)."""
        option = spec.option
        if self.timestep_s is not None:
            option.timestep = self.timestep_s
        if self.integrator is not None:
            option.integrator = INTEGRATORS[self.integrator]
        if self.cone is not None:
            option.cone = CONES[self.cone]
        if self.gravity_m_s2 is not None:
            option.gravity = [0.0, 0.0, -self.gravity_m_s2]
        if self.sleep is not None:
            bit = int(mujoco.mjtEnableBit.mjENBL_SLEEP)
            option.enableflags = (option.enableflags | bit) if self.sleep else (option.enableflags & ~bit)
        if self.solver_iterations is not None:
            option.iterations = self.solver_iterations
