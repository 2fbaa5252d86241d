"""MuJoCo Studio's web viewer, bound to one address, with a sim-side plugin for its controls.

This module has no ``from __future__ import annotations`` on purpose: Studio finds a handler's message type
from the annotation of its argument, which must be the class itself, not a string.
"""

import threading
from typing import Any

from mujoco.studio import app as studio_app
from mujoco.studio import launch_thread, messages, plugin, sim, sim_history, viewer_handle, viewer_protocol, web_viewer

SimHistorySnapshot = sim_history.SimHistorySnapshot


class Controls(plugin.SimPlugin):
    """What the person set with Studio's controls (pause, speed, a scrub on the timeline), kept on the sim side
    for whoever steps or plays: nothing here steps physics."""

    def __init__(self) -> None:
        self.step_control = sim.StepControl()
        self.seek: "int | None" = None

    def snapshot(self) -> messages.StepControlSnapshot:
        return messages.StepControlSnapshot.from_step_control(self.step_control)

    @messages.handler(priority=messages.Priority.INTERNAL)
    def _on_step_control(self, event: messages.StepControlSnapshot) -> bool:
        self.step_control.set_pause_state(event.pause_state)
        self.step_control.set_speed(event.speed)
        return True

    @messages.handler(priority=messages.Priority.INTERNAL)
    def _on_pause(self, event: messages.RequestPauseEvent) -> bool:
        self.step_control.set_pause_state(event.pause_state)
        self.handle.send_to_viewer(self.snapshot())
        return True

    @messages.handler(priority=messages.Priority.INTERNAL)
    def _on_scrub(self, event: sim_history.SimHistorySnapshot) -> bool:
        self.seek = event.index
        self.step_control.set_pause_state(sim.PauseState.NORMAL_PAUSED)
        self.handle.send_to_viewer(self.snapshot())
        return True

    def paused(self) -> bool:
        return bool(self.step_control.get_pause_state() != sim.PauseState.UNPAUSED)

    def speed(self) -> float:
        """Fraction of real time chosen in the viewer (Studio offers up to 100 %)."""
        return float(self.step_control.get_speed()) / 100.0


def bound_viewer_class(host: str) -> type:
    """Studio's WebViewer listening on ``host`` only. Studio 4.0.1's constructor sets ``_host = '::'`` (every
    interface) and binds it at once; this property keeps ours."""

    class BoundWebViewer(web_viewer.WebViewer):
        @property
        def _host(self) -> str:
            return host

        @_host.setter
        def _host(self, value: str) -> None:
            pass

    return BoundWebViewer


def launch(host: str, port: int, title: str, controls: Controls,
           timeout_s: float) -> "tuple[viewer_handle.ViewerHandle, int]":
    """Start the web viewer (with Studio's App UI) in its thread; returns its handle and port. Raises
    RuntimeError with the viewer's own error when it cannot start."""
    config = viewer_protocol.ViewerConfig(gfx="web", http_port=port, title=title, open_browser=False)
    viewer_class = bound_viewer_class(host)
    started = threading.Event()
    outcome: "dict[str, Any]" = {}

    def target(endpoint: Any) -> None:
        try:
            viewer = viewer_class(config, endpoint, plugins=[studio_app.App()])
        except BaseException as err:
            outcome["error"] = err
            started.set()
            raise
        outcome["port"] = viewer.port
        started.set()
        viewer_protocol.run_viewer_loop(viewer)

    handle = launch_thread.launch_thread(target, sim_plugins=[controls])
    if not started.wait(timeout_s) or "error" in outcome:
        try:
            handle.close()
        except Exception:  # noqa: BLE001 - the viewer thread's own error is the one to report
            pass
        raise RuntimeError(str(outcome.get("error") or f"no answer in {timeout_s:g} s"))
    return handle, int(outcome["port"])
