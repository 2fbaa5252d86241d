"""dezniro: MuJoCo labs for the DE NIRO robot."""

from dezniro import gl as _gl

_gl.configure()  # must run before anything imports mujoco

from dezniro.errors import DezniroError, InputError, RunFailure  # noqa: E402

__all__ = ["DezniroError", "InputError", "RunFailure"]
__version__ = "0.1.0"
