"""Choose MuJoCo's off-screen OpenGL backend before ``mujoco`` is imported.

MuJoCo reads ``MUJOCO_GL`` once, when the ``mujoco`` package is imported, so this runs from
``dezniro/__init__.py``. A user's own ``MUJOCO_GL`` always wins. Without a display we prefer EGL (Mesa's
software EGL works on a CPU-only machine) and fall back to OSMesa (Debian's ``libosmesa6``).
"""

from __future__ import annotations

import ctypes
import os

# The sonames Debian's packages install (libegl1, libosmesa6): probing them with dlopen costs about a
# millisecond, where ctypes.util.find_library imports subprocess and runs ldconfig (tens of ms at every start).
EGL_SONAMES = ("libEGL.so.1", "libEGL.so")
OSMESA_SONAMES = ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so")


def loadable(sonames: tuple[str, ...]) -> bool:
    """Whether the dynamic loader finds one of ``sonames``."""
    for name in sonames:
        try:
            ctypes.CDLL(name)
        except OSError:
            continue
        return True
    return False


def display_reachable() -> bool:
    """Whether ``DISPLAY`` or ``WAYLAND_DISPLAY`` names a display that exists: a local X display's socket
    (``:N`` is ``/tmp/.X11-unix/XN``), a remote one (``host:N``, which only connecting would tell), or a
    Wayland socket. A stale variable (no server behind it) would make GLFW fail, with warnings, mid-run."""
    display = os.environ.get("DISPLAY", "")
    if display:
        host, _, number = display.rpartition(":")
        if host not in ("", "unix"):
            return True
        if os.path.exists(f"/tmp/.X11-unix/X{number.split('.')[0]}"):
            return True
    wayland = os.environ.get("WAYLAND_DISPLAY", "")
    if wayland:
        runtime = os.environ.get("XDG_RUNTIME_DIR", "")
        return os.path.exists(wayland if os.path.isabs(wayland) else os.path.join(runtime, wayland))
    return False


def choose_backend() -> str | None:
    """The backend to use when the user set none: ``"egl"``, ``"osmesa"`` or None (use a display)."""
    if display_reachable():
        return None
    if loadable(EGL_SONAMES):
        return "egl"
    if loadable(OSMESA_SONAMES):
        return "osmesa"
    return "egl"  # fails later with a clear RenderError naming the packages to install


def configure() -> None:
    """Set ``MUJOCO_GL`` if the user has not."""
    if "MUJOCO_GL" not in os.environ:
        backend = choose_backend()
        if backend is not None:
            os.environ["MUJOCO_GL"] = backend


def missing_library() -> str | None:
    """What is missing for the chosen ``MUJOCO_GL`` backend to load, if a library is (None otherwise).

    Without libOSMesa, ``import mujoco`` with ``MUJOCO_GL=osmesa`` fails inside PyOpenGL with an
    AttributeError rather than an ImportError, so the caller needs to say what is missing itself."""
    backend = os.environ.get("MUJOCO_GL")
    if backend == "osmesa" and not loadable(OSMESA_SONAMES):
        return "libOSMesa is not installed (Debian: apt-get install libosmesa6), or unset MUJOCO_GL to use EGL"
    if backend == "egl" and not loadable(EGL_SONAMES):
        return "libEGL is not installed (Debian: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri)"
    return None
