"""Watching a run as it happens: an observer of the episode that shows each state on a screen at real time
(or the speed the person chose), and waits while they pause. It only reads the simulation: the state is copied
into the screen's own data. Closing the window lets the run finish at full speed."""

from __future__ import annotations

import time
from collections.abc import Callable

import mujoco
import numpy as np

from dezniro.viewer.screen import Screen

FRAME_S = 1.0 / 60.0  # how often the screen is sent a new state [s of wall time]
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


class LiveView:
    """An episode observer that shows the run on a screen and paces it to the screen's speed. The screen opens
    at the episode's reset, when the compiled model is known: ``open_screen(model)`` makes it."""

    def __init__(self, open_screen: Callable[[mujoco.MjModel], Screen]) -> None:
        self._open = open_screen
        self.screen: Screen | None = None
        self.frames = 0
        self._clock = time.perf_counter
        self._sleep = time.sleep

    def close(self) -> None:
        """Stop the viewer (after the run, or on Ctrl-C)."""
        if self.screen is not None:
            self.screen.close()
            self.screen = None

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, n_ticks: int) -> None:
        if self.screen is None:
            self.screen = self._open(model)
        self._model = model
        self._state = np.zeros(mujoco.mj_stateSize(model, _STATE))
        self._anchor_wall = self._clock()
        self._anchor_sim = data.time
        self._next_frame = 0.0
        self._watching = True
        self._show(data)

    def _show(self, data: mujoco.MjData) -> None:
        assert self.screen is not None
        mujoco.mj_getState(self._model, data, self._state, _STATE)
        mujoco.mj_setState(self.screen.model, self.screen.data, self._state, _STATE)
        self.screen.show()
        self.frames += 1

    def __call__(self, data: mujoco.MjData) -> None:
        if not self._watching or self.screen is None:
            return
        now = self._clock()
        if now >= self._next_frame:
            self._next_frame = now + FRAME_S
            self._show(data)
            if not self.screen.running():
                self._watching = False  # the window was closed: the run goes on without it
                return
            if self.screen.paused():
                while self.screen.paused() and self.screen.running():
                    self._sleep(FRAME_S)
                    self.screen.show()
                now = self._clock()
                self._anchor_wall, self._anchor_sim = now, data.time
        speed = self.screen.speed()
        if speed <= 0:
            return
        ahead = (data.time - self._anchor_sim) / speed - (now - self._anchor_wall)
        if ahead > 0.002:
            self._sleep(ahead)
        elif ahead < -0.1:  # the run is slower than asked: do not race to catch up afterwards
            self._anchor_wall, self._anchor_sim = now, data.time
