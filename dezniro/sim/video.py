"""Off-screen video: a recorder observer that renders at its own frame rate and streams to x264.

x264 runs in its own process (imageio-ffmpeg), so encoding overlaps with rendering and physics. The video
is written to a temporary file beside the target and renamed only when complete: an interrupted run
leaves no half-written ``video.mp4``. Its last frame is kept as ``poster.png``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import imageio_ffmpeg
import mujoco
import numpy as np

from dezniro.errors import RenderError
from dezniro.io import write_bytes_atomic
from dezniro.names import resolve

POSTER = "poster.png"  # the video's last frame, written beside it


@dataclass(frozen=True)
class VideoConfig:
    """Render settings. Shadows and reflections are off by default: on a CPU-only machine a 640x480 frame
    costs ~90 ms with MuJoCo's default 4096 shadow map and ~15 ms without shadows or reflections."""

    camera: str = "overview"
    width: int = field(default=640, metadata={"min": 16, "max": 3840})
    height: int = field(default=480, metadata={"min": 16, "max": 2160})
    fps: float = field(default=30.0, metadata={"gt": 0.0, "max": 240.0, "unit": "1/s"})
    shadows: bool = False
    reflections: bool = False
    quality: int = field(default=7, metadata={"min": 1, "max": 10})  # imageio-ffmpeg's 1..10 scale

    def check(self) -> tuple[str, str] | None:
        """Cross-field rule: x264 with yuv420p needs even frame sizes."""
        for key in ("width", "height"):
            if getattr(self, key) % 2:
                return key, f"expected an even number of pixels (H.264 yuv420p), got {getattr(self, key)}"
        return None


@dataclass(frozen=True)
class Marker:
    """A visual-only sphere drawn into the rendered scene (e.g. the current target), not part of physics."""

    pos: tuple[float, float, float]  # [m]
    radius_m: float = 0.08
    rgba: tuple[float, float, float, float] = (0.1, 0.9, 0.2, 0.6)
    to: tuple[float, float, float] | None = None  # set: a capsule from pos to here (a path segment)


MarkerFn = Callable[[float], Sequence[Marker]]


def make_renderer(model: mujoco.MjModel, config: VideoConfig) -> mujoco.Renderer:
    """A renderer with the configured size and flags; a clear RenderError if OpenGL cannot start."""
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, config.width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, config.height)
    try:
        renderer = mujoco.Renderer(model, height=config.height, width=config.width)
    except Exception as err:  # mujoco raises ImportError, RuntimeError or a GL error depending on the backend
        backend = os.environ.get("MUJOCO_GL", "(unset)")
        raise RenderError(
            f"cannot start off-screen rendering with MUJOCO_GL={backend}: {err}. Install Debian's libegl1 and "
            "libgl1-mesa-dri for EGL, or libosmesa6 and set MUJOCO_GL=osmesa; or run with --no-video"
        ) from err
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = config.shadows
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = config.reflections
    return renderer


def add_markers(scene: mujoco.MjvScene, markers: Sequence[Marker]) -> None:
    """Append marker spheres to an updated scene."""
    for marker in markers:
        if scene.ngeom >= scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        rgba = np.asarray(marker.rgba, dtype=np.float32)
        if marker.to is None:
            mujoco.mjv_initGeom(geom, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=np.array([marker.radius_m, 0.0, 0.0]),
                                pos=np.asarray(marker.pos, dtype=float), mat=np.eye(3).flatten(), rgba=rgba)
        else:
            mujoco.mjv_initGeom(geom, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=np.zeros(3), pos=np.zeros(3),
                                mat=np.eye(3).flatten(), rgba=rgba)
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, marker.radius_m,
                                 np.asarray(marker.pos, dtype=float), np.asarray(marker.to, dtype=float))
        scene.ngeom += 1


class Discarded(Exception):  # noqa: N818 - not an error: the signal to stop a video that is thrown away
    """Thrown into the encoder to stop it when the video is thrown away."""


class VideoRecorder:
    """Observer that renders a frame whenever simulated time passes the next frame time (its own fps)."""

    def __init__(self, path: Path, config: VideoConfig, markers: MarkerFn | None = None) -> None:
        self.path = Path(path)
        self.config = config
        self.markers = markers
        self.frames = 0
        self._writer: Generator[Any, Any, None] | None = None
        self._tmp = self.path.with_name(f".{self.path.stem}.partial{self.path.suffix}")

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, n_ticks: int) -> None:
        self._camera = resolve(model, mujoco.mjtObj.mjOBJ_CAMERA, self.config.camera)
        self._renderer = make_renderer(model, self.config)
        self._frame_dt = 1.0 / self.config.fps
        self._next_t = data.time
        self._writer = imageio_ffmpeg.write_frames(
            str(self._tmp),
            (self.config.width, self.config.height),
            fps=self.config.fps,
            codec="libx264",
            quality=self.config.quality,
            macro_block_size=2,
            ffmpeg_log_level="quiet",  # ffmpeg's own lines would reach the terminal around our one line
            # One x264 thread on its fastest preset: Mesa's software renderer already uses every core, and
            # an encoder competing with it costs render time (measured in `make bench`: the default preset
            # made a frame 1.2-1.35x a bare render, this 1.14-1.19x; the files are ~5x larger, ~60 kB/s).
            output_params=["-preset", "ultrafast", "-threads", "1"],
        )
        self._writer.send(None)
        self._frame = np.empty((self.config.height, self.config.width, 3), dtype=np.uint8)
        self.frames = 0

    def __call__(self, data: mujoco.MjData) -> None:
        if data.time + 1e-9 < self._next_t:
            return
        self._next_t += self._frame_dt
        renderer = self._renderer
        renderer.update_scene(data, camera=self._camera)
        if self.markers is not None:
            add_markers(renderer.scene, self.markers(data.time))
        assert self._writer is not None
        self._writer.send(renderer.render(out=self._frame))  # the pipe write completes before send returns
        self.frames += 1

    def finish(self) -> None:
        """Flush the encoder and move the complete file into place; the last frame becomes ``poster.png``
        beside it (the report's poster and the index's thumbnail)."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
            os.replace(self._tmp, self.path)
            if self.frames:
                write_bytes_atomic(self.path.with_name(POSTER), iio.imwrite("<bytes>", self._frame, extension=".png"))
        self._renderer.close()

    def abort(self) -> None:
        """Stop the encoder and delete the partial file (after an error or Ctrl-C). The writer is stopped by an
        exception thrown into it, not closed: closing one that has no frame yet logs imageio's "No frames have
        been written" on the terminal, for a file that is deleted anyway."""
        if self._writer is not None:
            try:
                self._writer.throw(Discarded())
            except Exception:  # noqa: BLE001, S110 - Discarded back, or the encoder already dead: the file goes
                pass
            self._writer = None
        self._tmp.unlink(missing_ok=True)
        renderer = getattr(self, "_renderer", None)
        if renderer is not None:
            renderer.close()
