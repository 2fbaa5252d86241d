"""The one run loop: a controller deciding each tick of an episode. Everything that runs a scenario uses it
(a dm_env environment steps the same episode from outside instead: it is the loop's other caller)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro import interrupts
from dezniro.sim.episode import HEALTH_CHECK_TICKS, Episode

Command = Sequence[float] | NDArray[np.float64]


class Controller(Protocol):
    """Reads the simulation state and returns a command; it never steps physics or writes ``data``."""

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Resolve names and allocate buffers; called once before the first tick."""

    def __call__(self, data: mujoco.MjData) -> Command:
        """The command for this tick (one value per actuator it drives)."""
        ...


@dataclass(frozen=True)
class LoopResult:
    """What the loop did: ticks run and simulated time [s]."""

    ticks: int
    sim_time_s: float


def run(
    episode: Episode, controller: Controller, seed: int = 0, progress: Callable[[float], None] | None = None
) -> LoopResult:
    """Reset the episode for ``seed`` and run it to the end under ``controller``.

    Raises:
        SimulationDiverged: MuJoCo reported a bad state or the state became non-finite.
    """
    episode.reset(seed)
    data = episode.data
    controller.reset(episode.model, data)
    n = episode.n_ticks
    for chunk in range(0, n, HEALTH_CHECK_TICKS):
        interrupts.check()  # a Ctrl-C or SIGTERM whose raise was dropped (inside a finaliser) stops it here
        episode.run_ticks(controller, min(HEALTH_CHECK_TICKS, n - chunk))
        if progress is not None:
            progress(chunk / n)
    episode.finish()
    if progress is not None:
        progress(1.0)
    return LoopResult(ticks=n, sim_time_s=n * episode.control_dt_s)
