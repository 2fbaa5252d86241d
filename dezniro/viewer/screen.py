"""Where a run is watched: MuJoCo's own viewer in a window where a display exists, else MuJoCo Studio's web
viewer (``mujoco.studio``: the page and the simulation state served over one port, drawn in the browser by its
WASM client), with Studio's controls: pause, speed, the timeline scrubber.

A screen owns its own ``MjModel`` copy and ``MjData``: whoever shows a state copies it into ``screen.data`` and
calls ``show()``. Nothing the viewer does (a perturbation, a reset, an option changed in its panel) can reach
the simulation being watched, which stays the only writer of its own data.

The web viewer listens on the loopback address unless an explicit ``host`` is given. (Studio 4.0.1 itself binds
every interface, with "no authentication"; ours binds the one address asked for.)
"""

from __future__ import annotations

import copy
import errno
import ipaddress
import os
import socket
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, Protocol

import mujoco

from dezniro.errors import InputError
from dezniro.viewer import studio

LOOPBACK = "127.0.0.1"
STARTUP_TIMEOUT_S = 30.0


class ViewerError(InputError):
    """The viewer cannot start as asked (an address that is not this machine's, a port in use, no display)."""


class Screen(Protocol):
    """A viewer showing states copied into its own ``data``."""

    model: mujoco.MjModel
    data: mujoco.MjData
    url: str | None

    def show(self) -> None:
        """Send ``data``'s state to the viewer; also reads the viewer's controls."""

    def running(self) -> bool:
        """False once the viewer has gone (its window closed)."""
        ...

    def paused(self) -> bool:
        """True while the person watching has paused."""
        ...

    def speed(self) -> float:
        """Playback speed chosen by the person watching, as a fraction of real time."""
        ...

    def take_seek(self) -> int | None:
        """A frame the person asked for on the timeline (0 the newest, negative older), once; else None."""
        ...

    def timeline(self, size: int, index: int, head_time_s: float, tail_time_s: float) -> None:
        """Tell the viewer's timeline how many frames there are and which one is shown."""

    def close(self) -> None:
        """Stop the viewer and free its port or window."""


def check_address(host: str, port: int) -> None:
    """Refuse, before anything starts, a host that is not an IP address of this machine or a port in use."""
    if not 0 <= port <= 65535:
        raise ViewerError(f"--port {port}: expected 0 (the first free port from 8080) to 65535")
    try:
        family = socket.AF_INET6 if ipaddress.ip_address(host.split("%")[0]).version == 6 else socket.AF_INET
    except ValueError:
        raise ViewerError(f"--host {host!r}: expected an IP address of this machine, e.g. {LOOPBACK}") from None
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as Studio binds: TIME_WAIT is no conflict
        sock.bind(socket.getaddrinfo(host, port, family, socket.SOCK_STREAM)[0][4])
        sock.listen(1)
    except OSError as err:
        if err.errno == errno.EADDRNOTAVAIL:
            raise ViewerError(f"--host {host}: not an address of this machine") from None
        if err.errno == errno.EADDRINUSE:
            raise ViewerError(f"--port {port}: already in use on {host}; pick another or 0 for a free one") from None
        raise ViewerError(f"cannot listen on {host}:{port}: {err.strerror or err}") from None
    finally:
        sock.close()


def _accepts(host: str, port: int, timeout_s: float) -> bool:
    """Wait until ``host:port`` accepts a connection (True), or ``timeout_s`` passes (False)."""
    deadline = time.monotonic() + timeout_s
    address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
    while time.monotonic() < deadline:
        with socket.socket(address[0], socket.SOCK_STREAM) as probe:
            probe.settimeout(1.0)
            if probe.connect_ex(address[4]) == 0:
                return True
        time.sleep(0.02)
    return False


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8 and ::1."""
    return ipaddress.ip_address(host.split("%")[0]).is_loopback


def has_display() -> bool:
    """A desktop to open a window on."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or sys.platform == "darwin"


def viewer_copy(model: mujoco.MjModel) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The viewer's own model and data: changes made in the viewer's panels stay there."""
    shown = copy.deepcopy(model)
    return shown, mujoco.MjData(shown)


# --- MuJoCo Studio's web viewer ------------------------------------------------------------------------


class WebScreen:
    """MuJoCo Studio's web viewer on one address and port, with Studio's own controls."""

    def __init__(self, model: mujoco.MjModel, title: str, host: str = LOOPBACK, port: int = 0,
                 speed: float = 1.0) -> None:
        check_address(host, port)
        self.model, self.data = viewer_copy(model)
        self.host = host
        self._rate = speed  # Studio's own speed control goes to 100 % at most: the rate multiplies it
        self._controls = studio.Controls()
        try:
            self._handle, self.port = studio.launch(host, port, title, self._controls, STARTUP_TIMEOUT_S)
        except RuntimeError as err:
            raise ViewerError(f"the web viewer did not start on {host}:{port}: {err}") from None
        shown = f"[{host}]" if ":" in host else host
        self.url: str | None = f"http://{shown}:{self.port}/"
        if not _accepts(host, self.port, STARTUP_TIMEOUT_S):  # Studio binds at once but listens from its thread
            self._close_quietly()
            raise ViewerError(f"the web viewer bound {host}:{self.port} but did not start listening")
        self._handle.set_model(self.model, data=self.data)
        self._handle.send_to_viewer(self._controls.snapshot())

    def show(self) -> None:
        self._handle.sync()

    def running(self) -> bool:
        return bool(self._handle.is_running())

    def paused(self) -> bool:
        return bool(self._controls.paused())

    def speed(self) -> float:
        return self._rate * self._controls.speed()

    def take_seek(self) -> int | None:
        seek, self._controls.seek = self._controls.seek, None
        return seek

    def timeline(self, size: int, index: int, head_time_s: float, tail_time_s: float) -> None:
        self._handle.send_to_viewer(studio.SimHistorySnapshot(
            size=size, index=index, head_time=head_time_s, tail_time=tail_time_s))

    def dispatch(self, message: Any) -> None:
        """Hand a message to the sim side as if the browser had sent it (for tests of the controls)."""
        self._handle.dispatch(message)

    def _close_quietly(self) -> None:
        try:
            self._handle.close()
        except Exception:  # noqa: BLE001 - the viewer thread's own error was already reported
            pass

    def close(self) -> None:
        self._close_quietly()


# --- MuJoCo's native viewer ----------------------------------------------------------------------------


class NativeScreen:
    """``mujoco.viewer.launch_passive`` in a window: space pauses, the arrow keys step a frame while paused."""

    KEY_SPACE, KEY_RIGHT, KEY_LEFT = 32, 262, 263

    def __init__(self, model: mujoco.MjModel, title: str, speed: float = 1.0) -> None:
        import mujoco.viewer

        self.model, self.data = viewer_copy(model)
        self.url: str | None = None
        self._paused = False
        self._speed = speed
        self._seek: int | None = None
        self._index = 0
        before = set(threading.enumerate())
        try:
            self._viewer = mujoco.viewer.launch_passive(self.model, self.data, key_callback=self._key)
        except Exception as err:  # GLFW cannot open a window: no display, or no GL
            raise ViewerError(f"cannot open MuJoCo's viewer window: {err}; use --viewer web") from err
        # The window's render thread (a daemon): close() waits for it, or the process could exit while it
        # still draws into a destroyed window (a GLXBadDrawable crash at exit).
        self._threads = [t for t in threading.enumerate() if t not in before]

    def _key(self, key: int) -> None:
        if key == self.KEY_SPACE:
            self._paused = not self._paused
        elif key in (self.KEY_LEFT, self.KEY_RIGHT) and self._paused:
            self._seek = self._index + (1 if key == self.KEY_RIGHT else -1)

    def show(self) -> None:
        mujoco.mj_forward(self.model, self.data)
        self._viewer.sync()

    def running(self) -> bool:
        return bool(self._viewer.is_running())

    def paused(self) -> bool:
        return self._paused

    def speed(self) -> float:
        return self._speed

    def take_seek(self) -> int | None:
        seek, self._seek = self._seek, None
        return seek

    def timeline(self, size: int, index: int, head_time_s: float, tail_time_s: float) -> None:
        self._index = index

    def close(self) -> None:
        self._viewer.close()
        for thread in self._threads:
            thread.join(timeout=5.0)


def open_screen(model: mujoco.MjModel, title: str, kind: str = "auto", host: str | None = None, port: int = 0,
                speed: float = 1.0, say: Callable[[str], None] = print) -> Screen:
    """The viewer asked for: ``native`` (a window), ``web`` (Studio's web viewer), or ``auto`` (a window where
    a display exists and no address was asked for, else the web viewer)."""
    if kind not in ("auto", "native", "web"):
        raise ViewerError(f"--viewer {kind!r}: expected auto, native or web")
    if kind == "native" or (kind == "auto" and host is None and has_display()):
        if host is not None:
            raise ViewerError("--host is for the web viewer; MuJoCo's window is on this machine's display")
        return NativeScreen(model, title, speed)
    bind = host or LOOPBACK
    screen = WebScreen(model, title, bind, port, speed)
    say(f"viewer: {screen.url}  (Ctrl-C stops)")
    if not is_loopback(bind):
        say(f"viewer: WARNING: listening on {bind}, not only this machine: no authentication or encryption; "
            "anyone who can reach this address can watch the run and use the viewer's controls")
    return screen
