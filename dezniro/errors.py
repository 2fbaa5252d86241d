"""The project's exception hierarchy, in two families by outcome.

- ``InputError``: what the user gave cannot run (a bad scenario file or ``--set``, a model that does not build,
  a pose out of reach, an output folder in use, no renderer). Nothing has run; the command prints one line
  that says what to change and exits with code 2 (``EXIT_BAD_INPUT``).
- ``RunFailure``: the run started and failed (the physics diverged, a controller found no command, the
  results could not be written). The command prints one line and exits with code 1 (``EXIT_RUN_FAILED``), the
  exit code of a run whose success criteria do not hold.

A pose out of reach is an ``InputError`` where the file's keys are checked; found while a run is built (an IK
step of a sequence), it ends that run before anything moves, and the runner records it as an unreachable
result with the residuals.
"""

EXIT_BAD_INPUT = 2
EXIT_RUN_FAILED = 1


class DezniroError(Exception):
    """Base class of every error dezniro raises on purpose; ``exit_code`` is what a command exits with."""

    exit_code = EXIT_BAD_INPUT


class InputError(DezniroError):
    """Bad input: nothing ran (exit code 2)."""

    exit_code = EXIT_BAD_INPUT


class RunFailure(DezniroError):
    """A run that started and failed (exit code 1), with the reason."""

    exit_code = EXIT_RUN_FAILED


class ScenarioError(InputError):
    """A scenario file, or a ``--set`` override, is malformed or out of range."""


class ModelError(InputError):
    """A model cannot be built: an unknown body, site, camera or joint name, or a bad edit."""


class UnreachablePose(InputError):
    """A pose lies outside an arm's reach: a Cartesian target outside the workspace, or a pose the IK cannot
    reach within tolerance (the message gives the position and orientation residuals)."""


class RenderError(InputError):
    """No off-screen OpenGL backend could be started."""


class OutputError(InputError):
    """The output folder exists, is in use, or cannot be created."""


class SimulationDiverged(RunFailure):
    """The physics produced a MuJoCo warning or a non-finite state; the run is stopped."""


class ControllerFailed(RunFailure):
    """A controller could not compute a command mid-run (e.g. mink's QP has no solution); the run is stopped."""


class RunFault(RunFailure):
    """The run could not write its outputs (a full disk, a folder deleted, the video encoder gone); nothing of
    the run is left in its folder."""
