"""One simulated episode: a compiled model, its controller, what to log, and the run through the step loop."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco

from dezniro.sim import loop
from dezniro.sim.observers import TrajectoryLogger
from dezniro.sim.video import MarkerFn, VideoConfig, VideoRecorder


@dataclass
class Episode:
    """Everything the step loop needs for one run; built by a task from a scenario."""

    spec: mujoco.MjSpec
    model: mujoco.MjModel
    data: mujoco.MjData
    controller: loop.Controller
    log_sites: Sequence[str] = ()
    log_bodies: Sequence[str] = ()
    markers: MarkerFn | None = None
    extra_observers: list[loop.Observer] = field(default_factory=list)
    # Named pairs of geom-id sets whose contacts the trajectory counts per tick, e.g. base vs walls.
    watch_contacts: dict[str, tuple[Sequence[int], Sequence[int]]] = field(default_factory=dict)


def simulate(
    episode: Episode,
    duration_s: float,
    control_dt_s: float,
    video_path: Path | None = None,
    video: VideoConfig | None = None,
    progress: Callable[[float], None] | None = None,
) -> tuple[TrajectoryLogger, int]:
    """Run the episode, logging its trajectory and, if ``video_path`` is given, recording a video.

    Returns:
        The trajectory logger and the number of video frames written.
    """
    logger = TrajectoryLogger(sites=episode.log_sites, bodies=episode.log_bodies, watch_contacts=episode.watch_contacts)
    observers: list[loop.Observer] = [logger, *episode.extra_observers]
    recorder = None
    if video_path is not None:
        recorder = VideoRecorder(video_path, video or VideoConfig(), episode.markers)
        observers.append(recorder)
    try:
        loop.run(episode.model, episode.data, episode.controller, observers, duration_s, control_dt_s, progress)
    except BaseException:
        if recorder is not None:
            recorder.abort()
        raise
    if recorder is not None:
        recorder.finish()
    return logger, (recorder.frames if recorder is not None else 0)
