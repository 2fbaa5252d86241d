"""dezniro: MuJoCo labs for the DE NIRO robot.

``dezniro.run(scenario, ...)`` runs a scenario and returns its ``Result``; ``dezniro.load(scenario)`` gives the
validated scenario (``dezniro.api``). They load MuJoCo and the tasks on first use, so that importing the
package (as every console script does first) stays light.
"""

from typing import Any

from dezniro import gl as _gl

_gl.configure()  # must run before anything imports mujoco

from dezniro.errors import DezniroError, InputError, RunFailure  # noqa: E402
from dezniro.version import __version__  # noqa: E402

__all__ = ["DezniroError", "InputError", "Result", "RunFailure", "__version__", "load", "run"]


def __getattr__(name: str) -> Any:
    """``run``, ``load`` and ``Result`` from ``dezniro.api``, imported when first asked for."""
    if name in ("run", "load", "Result"):
        from dezniro import api

        return getattr(api, name)
    raise AttributeError(f"module 'dezniro' has no attribute {name!r}")
