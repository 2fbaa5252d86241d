"""Ctrl-C and SIGTERM for the commands, honoured at any moment, however many arrive.

The commands' handler (``request``, installed by ``guarded``) notes the signal, then raises
``KeyboardInterrupt`` where the program is. Python drops an exception raised inside a finaliser or a lock
release of logging's ("Exception ignored in ..."), so the note stays: the run loop asks at every health check
(``check``) and raises it there. Where nothing may be cut short (writing a run's results, removing a partial
video), ``held`` notes signals without acting, for the caller to record.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from typing import Any

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_requested: list[int] = []


def request(signum: int, frame: Any) -> None:
    """The commands' handler of SIGINT and SIGTERM: noted, and raised as ``KeyboardInterrupt``."""
    _requested.append(signum)
    raise KeyboardInterrupt


def requested() -> bool:
    """Whether a Ctrl-C or SIGTERM came since the command started."""
    return bool(_requested)


def check() -> None:
    """At a safe point: raise ``KeyboardInterrupt`` if a signal came whose raise was dropped."""
    if _requested:
        raise KeyboardInterrupt


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """For a command's whole run: SIGINT and SIGTERM go to ``request`` (one the process ignores, as a
    background job's SIGINT, stays ignored), and a raise of ours that Python drops inside a finaliser is not
    printed ("Exception ignored in ... KeyboardInterrupt" on the terminal): its note stands, and the next safe
    point acts on it. The handlers and hook before are restored, and the notes forgotten, after."""
    previous = {s: signal.getsignal(s) for s in SIGNALS}
    previous_hook = sys.unraisablehook

    def unraisable(info: Any) -> None:
        if not (_requested and isinstance(info.exc_value, KeyboardInterrupt)):
            previous_hook(info)

    _requested.clear()
    sys.unraisablehook = unraisable
    for s, handler in previous.items():
        if handler is not signal.SIG_IGN:
            signal.signal(s, request)
    try:
        yield
    finally:
        for s, handler in previous.items():
            if handler is not None:
                signal.signal(s, handler)
        sys.unraisablehook = previous_hook
        _requested.clear()


def ignore_from_now() -> None:
    """A console script whose command has returned: its outcome is decided and written, so a late Ctrl-C or
    SIGTERM while Python shuts down changes nothing (it would kill the process with -2 instead of its exit
    code). Signals the process ignored stay ignored."""
    for s in SIGNALS:
        signal.signal(s, signal.SIG_IGN)


@contextlib.contextmanager
def held() -> Iterator[Callable[[], bool]]:
    """Inside the block, Ctrl-C (SIGINT) and SIGTERM are noted instead of acted on (in the main thread, where
    Python runs signal handlers); yields a function that says whether one came. The handlers before are
    restored on leaving: the caller records a noted signal itself."""
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    came: list[int] = []

    def note(signum: int, frame: Any) -> None:
        came.append(signum)
        _requested.append(signum)

    previous = {s: signal.getsignal(s) for s in SIGNALS}
    for s, handler in previous.items():
        if handler is not signal.SIG_IGN:  # a signal the process ignores stays ignored
            signal.signal(s, note)
    try:
        yield lambda: bool(came)
    finally:
        for s, handler in previous.items():
            if handler is not None:
                signal.signal(s, handler)


def guarded(prog: str, entry: Callable[[], int]) -> int:
    """Run ``entry`` with Ctrl-C and SIGTERM handled by this module (SIGTERM as Ctrl-C: the run
    stops, its folder says so, nothing is half-written), and a Ctrl-C that escapes it (only one during start-up
    can) reported in one line, exit 130."""
    try:
        with handled():
            return entry()
    except KeyboardInterrupt:
        print(f"{prog}: interrupted before it started; nothing was written", file=sys.stderr)
        return 130


def finished(code: int) -> int:
    """The exit code of a console script whose command has returned; late signals are ignored from here."""
    ignore_from_now()
    return code
