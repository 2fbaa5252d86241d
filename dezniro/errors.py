"""The project's exception hierarchy.

Every error a user can cause (a bad scenario file, an unreachable target, a missing renderer) is a
``DezniroError`` whose message says what to change. The CLI prints it as one line and exits with code 2.
"""


class DezniroError(Exception):
    """Base class of every error dezniro raises on purpose."""


class ScenarioError(DezniroError):
    """A scenario file, or a ``--set`` override, is malformed or out of range."""


class ModelError(DezniroError):
    """A model cannot be built: an unknown body, site, camera or joint name, or a bad edit."""


class UnreachableError(DezniroError):
    """A Cartesian target lies outside the arm's workspace."""


class RenderError(DezniroError):
    """No off-screen OpenGL backend could be started."""


class OutputError(DezniroError):
    """The output folder exists, or cannot be written."""


class SimulationDiverged(DezniroError):
    """The physics produced a MuJoCo warning or a non-finite state; the run is stopped.

    This is a failed *run* (exit code 1), not bad input.
    """


class ControllerFailed(DezniroError):
    """A controller could not compute a command mid-run (e.g. mink's QP has no solution); the run is stopped.

    Like a diverged simulation, this is a failed *run* (exit code 1) with the reason, not bad input.
    """
