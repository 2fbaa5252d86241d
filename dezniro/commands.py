"""The console scripts' entry points (``[project.scripts]`` in pyproject.toml).

A console script imports its entry point's module before it calls anything, and a Ctrl-C while that import
runs is a traceback nobody can catch. So the entry points live here, in a module that imports only the
standard library, and each imports its command inside ``guarded``: from here on a Ctrl-C at any moment is one
line and exit 130 (the commands handle theirs once running), and SIGTERM is handled as Ctrl-C. What runs
before this module is Python's own start-up and ``dezniro/__init__.py``, which is kept light for this reason.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from dezniro import interrupts  # the standard library only, like this module


def guarded(prog: str, entry: Callable[[], int]) -> int:
    """Run ``entry`` with Ctrl-C and SIGTERM handled by ``dezniro.interrupts`` (SIGTERM as Ctrl-C: the run
    stops, its folder says so, nothing is half-written), and a Ctrl-C that escapes it (only one during start-up
    can) reported in one line, exit 130."""
    try:
        with interrupts.handled():
            return entry()
    except KeyboardInterrupt:
        print(f"{prog}: interrupted before it started; nothing was written", file=sys.stderr)
        return 130


def finished(code: int) -> int:
    """The exit code of a console script whose command has returned; late signals are ignored from here."""
    interrupts.ignore_from_now()
    return code


def run_scenario() -> int:
    """``run-scenario`` (dezniro.cli.main)."""
    def entry() -> int:
        from dezniro.cli import main
        return main()
    return finished(guarded("run-scenario", entry))


def replay() -> int:
    """``replay`` (dezniro.cli.replay_main)."""
    def entry() -> int:
        from dezniro.cli import replay_main
        return replay_main()
    return finished(guarded("replay", entry))


def run_sweep() -> int:
    """``run-sweep`` (dezniro.campaign.cli.sweep_main)."""
    def entry() -> int:
        from dezniro.campaign.cli import sweep_main
        return sweep_main()
    return finished(guarded("run-sweep", entry))


def run_tune() -> int:
    """``run-tune`` (dezniro.campaign.cli.tune_main)."""
    def entry() -> int:
        from dezniro.campaign.cli import tune_main
        return tune_main()
    return finished(guarded("run-tune", entry))
