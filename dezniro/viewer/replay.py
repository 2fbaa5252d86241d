"""Replaying a run folder: ``scene.mjb`` (the exact model that ran) and the states logged in
``trajectory.npz``, played on a screen at real time or a chosen rate, with pause and the timeline scrubber.
It never simulates: every frame shown is a logged state, set on the viewer's data as it was recorded."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.errors import InputError
from dezniro.viewer.screen import Screen

FRAME_S = 1.0 / 60.0  # wall time between frames sent to the screen [s]


class ReplayError(InputError):
    """A folder that cannot be replayed: no model, no log, or a log that does not fit the model."""


@dataclass(frozen=True)
class Log:
    """The logged states of one run: time [s], qpos, qvel, and (when the model has them) act and mocap poses."""

    model: mujoco.MjModel
    time: NDArray[np.float64]
    fields: dict[str, NDArray[np.float64]]

    @property
    def n(self) -> int:
        return len(self.time)

    def set(self, k: int, data: mujoco.MjData) -> None:
        """Put logged state ``k`` into ``data`` (positions, velocities, activations, mocap poses, time)."""
        data.time = self.time[k]
        for name, values in self.fields.items():
            getattr(data, name)[...] = values[k].reshape(getattr(data, name).shape)


def load_log(run_dir: Path) -> Log:
    """The model and states of a run folder; a ReplayError names what is missing or wrong."""
    if not run_dir.is_dir():
        raise ReplayError(f"{run_dir}: no such run folder")
    mjb, npz = run_dir / "scene.mjb", run_dir / "trajectory.npz"
    for path, what in ((mjb, "the compiled model"), (npz, "the logged states")):
        if not path.is_file():
            raise ReplayError(f"{run_dir}: no {path.name} ({what}); replay needs a run folder written by "
                              "run-scenario from a task that simulates")
    try:
        model = mujoco.MjModel.from_binary_path(str(mjb))
    except Exception as err:  # noqa: BLE001 - MuJoCo raises ValueError or its own errors for a bad file
        raise ReplayError(f"{mjb}: not a MuJoCo model: {err}") from None
    try:
        with np.load(npz) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as err:  # noqa: BLE001 - a truncated or foreign file
        raise ReplayError(f"{npz}: cannot read: {err}") from None
    if "time" not in arrays or "qpos" not in arrays:
        raise ReplayError(f"{npz}: no 'time' and 'qpos' arrays")
    sizes = {"qpos": model.nq, "qvel": model.nv, "act": model.na, "mocap_pos": 3 * model.nmocap,
             "mocap_quat": 4 * model.nmocap}
    fields = {}
    for name, size in sizes.items():
        if name not in arrays:
            continue
        values = arrays[name].reshape(len(arrays[name]), -1)
        if values.shape != (len(arrays["time"]), size):
            raise ReplayError(f"{npz}: '{name}' has shape {values.shape}, the model needs ({len(arrays['time'])}, "
                              f"{size}); the log and scene.mjb are from different runs")
        fields[name] = values
    return Log(model=model, time=arrays["time"], fields=fields)


class Player:
    """Which logged frame to show at each moment: plays at ``rate`` x the screen's speed, pauses, seeks.

    ``advance(wall_dt)`` moves the playhead by ``wall_dt`` of wall time; ``seek(k)`` jumps to frame k.
    """

    def __init__(self, time_s: NDArray[np.float64], rate: float = 1.0, loop: bool = False) -> None:
        self.time = time_s
        self.rate = rate
        self.loop = loop
        self.t = float(time_s[0])
        self.frame = 0
        self.ended = False

    def advance(self, wall_dt: float, speed: float = 1.0) -> int:
        t_end = float(self.time[-1])
        self.t += wall_dt * self.rate * speed
        if self.t >= t_end:
            if self.loop:
                span = t_end - float(self.time[0])
                self.t = float(self.time[0]) + ((self.t - float(self.time[0])) % span if span > 0 else 0.0)
            else:
                self.t, self.ended = t_end, True
        self.frame = min(int(np.searchsorted(self.time, self.t + 1e-9, side="right")) - 1, len(self.time) - 1)
        return self.frame

    def seek(self, frame: int) -> int:
        self.frame = int(np.clip(frame, 0, len(self.time) - 1))
        self.t = float(self.time[self.frame])
        self.ended = False
        return self.frame


def play(log: Log, screen: Screen, rate: float = 1.0, loop: bool = False,
         clock: Callable[[], float] = time.perf_counter, sleep: Callable[[float], None] = time.sleep,
         until: Callable[[], bool] | None = None) -> int:
    """Play ``log`` on ``screen`` until the viewer goes (or ``until()`` is true); returns frames shown.

    At the end of the log the player pauses on the last frame (or starts over with ``loop``); the timeline
    scrubber and the arrow keys move it; it never simulates.
    """
    player = Player(log.time, rate, loop)
    n = log.n
    shown = 0
    last_shown = -1
    before = clock()
    while screen.running() and not (until is not None and until()):
        now = clock()
        seek = screen.take_seek()
        if seek is not None:
            player.seek(n - 1 + seek)  # the timeline counts back from the newest frame, 0
        elif not screen.paused() and not player.ended:
            player.advance(now - before, screen.speed())
        before = now
        if player.frame != last_shown:
            log.set(player.frame, screen.data)
            screen.timeline(n, player.frame - (n - 1), float(log.time[-1]), float(log.time[0]))
            last_shown = player.frame
        screen.show()
        shown += 1
        sleep(FRAME_S)
    return shown
