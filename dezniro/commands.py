"""The console scripts' entry points (``[project.scripts]`` in pyproject.toml).

A console script imports its entry point's module before it calls anything, and a Ctrl-C while that import
runs is a traceback nobody can catch. So the entry points live here, in a module that imports only the
standard library, and each imports its command inside ``guarded``: from here on a Ctrl-C at any moment is one
line and exit 130 (the commands handle theirs once running), and SIGTERM is handled as Ctrl-C. What runs
before this module is Python's own start-up and ``dezniro/__init__.py``, which is kept light for this reason.
"""

from __future__ import annotations

from dezniro.interrupts import finished, guarded  # the standard library only, like this module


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
