"""Your own controller in any scenario: a class in a file of yours, plugged into one actuator group.

A scenario file names it (``[controllers] left_arm = "my_controller.py:MyTwist"``, the path relative to the
scenario file) or the command line does (``run-scenario velocity-circle --controller
left_arm=my_controller.py:MyTwist``), or the Python API is handed an instance (``dezniro.run(...,
controllers={"left_arm": MyTwist()})``). The class is created with no arguments, then::

    reset(self, model, data, task)    once per episode: task is a GroupTask (below)
    __call__(self, data) -> array     every control tick: one command per actuator of the group, in order

It reads ``data`` (MuJoCo's state at this tick, with positions, site poses, Jacobians' inputs up to date) and
never writes it. The run is measured and judged exactly as with the task's own controller.

What ``task`` hands you is what the lab hands the student for that group: the group's actuators (name, kind,
control range), the joints they drive (in actuator order), the control period, and the task's reference as a
function of time, ``task.reference(t)``; ``task.settings`` is the file's section for the task's own controller
(the arm's ``[controller]`` gains, the velocity task's ``[controller]``: damping, the twist's Δt, ...), so a
controller of yours can use the file's numbers and a sweep's rows; ``task.posture`` the velocity task's
posture target (joint angles [rad]) when its file asks for the posture task:

- a joint-space task (the 3-link arm; a sequence's arm): ``JointReference(q, qd, qdd)`` [rad, rad/s, rad/s²];
- a velocity task's arm: ``HandPose(position, quaternion)``, the hand (TCP site) pose to track [m; w x y z];
- a torque task's arm: the servo stage's ``JointReference``, and ``task.settings`` the force stage (a
  ``ForceStage``: its start time and phases, each phase's force, reference point and stop, and the gains);
- a gripper: ``GripperReference(opening_m)``, the finger target of the step timeline;
- the base: ``PathReference(path_m)``, the planned path's waypoints in the plane [m].

Faults in your code are yours and say so: an exception stops the run (exit 1) with the traceback of your
frames and ``metrics.json`` naming the group and the time; a command of the wrong shape, NaN or infinite
stops it with one line naming the group, the tick and what was expected; a file or class that does not exist,
or a class without ``reset`` and ``__call__``, is refused before anything runs (exit 2).
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import sys
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.control.groups import actuator_kind
from dezniro.errors import ControllerFailed, ScenarioError
from dezniro.names import resolve
from dezniro.scenario.schema import CONTROLLER_SPEC

Vec = NDArray[np.float64]
HOLD = "hold"
PACKAGE_DIR = str(Path(__file__).resolve().parent.parent)


class JointReference(NamedTuple):
    """Where the joints should be at a time: positions [rad], velocities [rad/s], accelerations [rad/s²]."""

    q: Vec
    qd: Vec
    qdd: Vec


class HandPose(NamedTuple):
    """Where the hand (its TCP site) should be at a time: position [m] and orientation (w, x, y, z)."""

    position: Vec
    quaternion: Vec


class GripperReference(NamedTuple):
    """The finger target of the step timeline at a time: each finger's opening [m]."""

    opening_m: float


class PathReference(NamedTuple):
    """The base's planned path: waypoints in the plane [m], start to goal (the same at every time)."""

    path_m: Vec


@dataclass(frozen=True)
class Handout:
    """What a task gives a group's controller besides the model: its reference as a function of time [s],
    the file's settings of the task's own controller of that group (a typed section: the arm's
    ``ControllerConfig``, the velocity task's ``VelocityControllerConfig``, a torque task's ``ForceStage``),
    the posture target [rad] of a velocity task's posture term, and why no controller of the user's may take
    the group's place (None: one may; e.g. a torque law that MuJoCo runs in the group's own actuators)."""

    reference: Callable[[float], Any]
    settings: Any = None
    posture: Vec | None = None
    refuse: str | None = None


@dataclass(frozen=True)
class Actuator:
    """One actuator of the group: its name, its kind (``position``, ``velocity`` or ``motor``: the command is
    a joint angle [rad], a rate [rad/s] or a torque [N·m] / force [N]) and its control range."""

    name: str
    kind: str
    ctrlrange: tuple[float, float]


@dataclass(frozen=True)
class GroupTask:
    """What ``reset`` receives: the group's name, its actuators (in command order), the joints they drive (in
    the same order), the control period ``dt`` [s], the reference ``reference(t)``, the file's ``settings``
    of the task's own controller, and a velocity task's ``posture`` target (see ``Handout``)."""

    group: str
    actuators: tuple[Actuator, ...]
    joints: tuple[str, ...]
    dt: float
    reference: Callable[[float], Any]
    settings: Any = None
    posture: Vec | None = None


class UserController(Protocol):
    """The shape of a controller of yours (see the module docstring)."""

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, task: GroupTask) -> None: ...

    def __call__(self, data: mujoco.MjData) -> Any: ...


@dataclass(frozen=True)
class Origin:
    """Where a user controller came from, for ``run.json``: its file (None for an instance handed to the
    Python API), its class, and the file's SHA-256."""

    file: str | None
    cls: str
    sha256: str | None

    def as_dict(self) -> dict[str, str | None]:
        return {"file": self.file, "class": self.cls, "sha256": self.sha256}


def resolve_path(text: str, base_dir: Path) -> tuple[Path, str]:
    """The file (relative paths from ``base_dir``) and the class name of a ``file.py:ClassName``."""
    match = CONTROLLER_SPEC.fullmatch(text)
    assert match is not None, text  # checked when the file was read
    path = Path(match["file"])
    return (path if path.is_absolute() else base_dir / path), match["cls"]


def load_class(text: str, base_dir: Path, where: str) -> tuple[type, Origin]:
    """Import the class that ``text`` names (``file.py:ClassName``).

    Raises:
        ScenarioError: one line naming ``where`` (the scenario key or the flag): the file or class does not
            exist, the file does not import (its error, with the line), or the class lacks reset or __call__.
    """
    path, name = resolve_path(text, base_dir)
    try:
        source = path.read_bytes()
    except OSError as err:
        raise ScenarioError(f"{where}: cannot read the controller file {path}: {err.strerror or err}") from None
    module_name = f"dezniro_user_{hashlib.sha256(str(path.resolve()).encode()).hexdigest()[:12]}"
    spec = importlib.util.spec_from_file_location(module_name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module  # dataclasses and pickling look their module up by name
    try:
        spec.loader.exec_module(module)
    except Exception as err:  # noqa: BLE001 - the user's file: its error is theirs, said in one line with its line
        del sys.modules[module_name]
        frames = [f for f in traceback.extract_tb(err.__traceback__) if f.filename == str(path)]
        line = f" (line {frames[-1].lineno})" if frames else (f" (line {err.lineno})" if isinstance(
            err, SyntaxError) and err.lineno else "")
        raise ScenarioError(f"{where}: {path} does not import{line}: {type(err).__name__}: {err}") from None
    cls = getattr(module, name, None)
    if not isinstance(cls, type):
        found = sorted(n for n, v in vars(module).items() if isinstance(v, type) and v.__module__ == module_name)
        raise ScenarioError(f"{where}: {path} has no class {name!r}; its classes: {', '.join(found) or '(none)'}")
    missing = [m for m in ("reset", "__call__") if not defines(cls, m)]
    if missing:
        raise ScenarioError(f"{where}: class {name} in {path} has no {' or '.join(missing)}; a controller needs "
                            "reset(self, model, data, task) and __call__(self, data) -> commands")
    return cls, Origin(str(path), name, hashlib.sha256(source).hexdigest())


def defines(cls: type, method: str) -> bool:
    """Whether ``cls`` (or a base of its other than ``object``) defines ``method`` (every class is callable,
    so ``callable(cls.__call__)`` would not tell)."""
    return any(callable(vars(k).get(method)) for k in cls.__mro__ if k is not object)


def as_override(group: str, text: str, base_dir: Path, where: str) -> str:
    """``group = text`` (``hold`` or ``file.py:Class``, the file relative to ``base_dir``) as the ``--set``
    override of the scenario's ``controllers.<group>``, the file made absolute; the class is loaded now, so a
    missing file or class is one line naming ``where`` (a flag, an argument).

    Raises:
        ScenarioError: ``text`` is malformed, or its controller cannot be loaded.
    """
    if not group or not (text == HOLD or CONTROLLER_SPEC.fullmatch(text)):
        raise ScenarioError(f"{where}: expected GROUP=path/to/file.py:ClassName or GROUP=hold")
    if text != HOLD:
        load_class(text, base_dir, where)
        path, cls = resolve_path(text, base_dir)
        text = f"{path.resolve()}:{cls}"
    return f"controllers.{group}={json.dumps(text)}"


def user_traceback(err: BaseException) -> str:
    """The traceback of ``err`` with dezniro's own frames left out: what the user's code did."""
    frames = [f for f in traceback.extract_tb(err.__traceback__) if not f.filename.startswith(PACKAGE_DIR)]
    lines = ["Traceback (most recent call last):\n", *traceback.format_list(frames),
             *traceback.format_exception_only(type(err), err)]
    return "".join(lines)


class ControllerRaised(ControllerFailed):
    """A user's controller raised: the group, the simulated time [s], where the controller came from, and the
    traceback of the user's frames (None for an exercise's stub, whose NotImplementedError says what to fill
    in). Built with ``of``; its arguments are all it holds, so it pickles back from a sweep's worker."""

    def __init__(self, message: str, group: str, time_s: float, origin: Origin, traceback: str | None) -> None:
        super().__init__(message, group, time_s, origin, traceback)
        self.message, self.group, self.time_s, self.origin, self.traceback = message, group, time_s, origin, traceback

    def __str__(self) -> str:
        return self.message

    @classmethod
    def of(cls, group: str, time_s: float, origin: Origin, err: BaseException) -> ControllerRaised:
        """The error for ``err``, raised by the ``group`` controller at ``time_s``."""
        if isinstance(err, NotImplementedError):  # an exercise's stub: one line says what to fill in
            return cls(f"the {group} controller ({origin.cls}) is not filled in yet: {err}", group, time_s, origin,
                       None)
        return cls(f"the {group} controller ({origin.cls}) raised at t = {time_s:.3f} s: {type(err).__name__}: "
                   f"{err}", group, time_s, origin, user_traceback(err))


class Plugged:
    """A user's controller in a group's place: hands it the ``GroupTask`` at reset, and checks every command
    (shape, finite) before it reaches the actuators."""

    def __init__(self, group: str, actuators: tuple[str, ...], handout: Handout | None, control_dt_s: float,
                 user: Any, origin: Origin) -> None:
        self.group, self.actuator_names, self.handout = group, actuators, handout
        self.dt, self.user, self.origin = control_dt_s, user, origin

    def task(self, model: mujoco.MjModel) -> GroupTask:
        """The group's ``GroupTask`` in ``model``."""
        ids = [resolve(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in self.actuator_names]
        actuators = tuple(Actuator(name, actuator_kind(model, a), (float(model.actuator_ctrlrange[a][0]),
                                                                   float(model.actuator_ctrlrange[a][1])))
                          for name, a in zip(self.actuator_names, ids))
        joints = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(model.actuator_trnid[a][0])) or ""
                       if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT else "" for a in ids)
        handout = self.handout or Handout(reference=_no_reference(self.group))
        return GroupTask(self.group, actuators, joints, self.dt, handout.reference, handout.settings,
                         handout.posture)

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.n = len(self.actuator_names)
        self.tick = 0
        try:
            self.user.reset(model, data, self.task(model))
        except Exception as err:  # the user's code: reported with the user's frames
            raise ControllerRaised.of(self.group, float(data.time), self.origin, err) from err

    def __call__(self, data: mujoco.MjData) -> Vec:
        try:
            command = self.user(data)
        except Exception as err:  # the user's code: reported with the user's frames
            raise ControllerRaised.of(self.group, float(data.time), self.origin, err) from err
        self.tick += 1
        try:
            out = np.asarray(command, dtype=np.float64)
        except (TypeError, ValueError):
            out = None
        if out is None or out.shape != (self.n,):
            got = f"shape {out.shape}" if out is not None else f"a {type(command).__name__}"
            self._fail(data, f"returned {got}, expected {self.n} numbers (one per actuator: "
                             f"{', '.join(self.actuator_names)})")
        assert out is not None
        if not np.isfinite(out).all():
            bad = [self.actuator_names[i] for i in np.flatnonzero(~np.isfinite(out))]
            self._fail(data, f"returned a non-finite command for {', '.join(bad)}: {out.tolist()}")
        return out

    def _fail(self, data: mujoco.MjData, what: str) -> None:
        raise ControllerFailed(f"the {self.group} controller ({self.origin.cls}) at tick {self.tick} "
                               f"(t = {data.time:.3f} s) {what}")


def _no_reference(group: str) -> Callable[[float], Any]:
    def reference(t: float) -> Any:
        raise ScenarioError(f"this task gives the {group} group no reference")
    return reference


def plug(groups: Mapping[str, tuple[str, ...]], controllers: Mapping[str, Any], handouts: Mapping[str, Handout],
         control_dt_s: float, wanted: Mapping[str, Any], base_dir: Path,
         where: Callable[[str], str]) -> dict[str, Any]:
    """``controllers`` (the task's own, by group) with the ``wanted`` ones in their place: ``"hold"`` (the
    group holds where it starts: left out of the result), ``"file.py:Class"`` (relative to ``base_dir``) or an
    instance. ``where(group)`` names the scenario key (or the argument) in errors.

    Raises:
        ScenarioError: no such group, or a controller that cannot be loaded.
    """
    out = dict(controllers)
    for group, value in wanted.items():
        if group not in groups:
            raise ScenarioError(f"{where(group)}: no such actuator group; valid: {', '.join(groups)}")
        refused = handouts[group].refuse if group in handouts else None
        if refused is not None:
            raise ScenarioError(f"{where(group)}: {refused}")
        if isinstance(value, str) and value == HOLD:
            out.pop(group, None)
            continue
        if isinstance(value, str):
            cls, origin = load_class(value, base_dir, where(group))
            try:
                user = cls()
            except Exception as err:  # noqa: BLE001 - the user's constructor: its error is theirs
                raise ScenarioError(f"{where(group)}: {origin.cls}() failed: {type(err).__name__}: {err} "
                                    "(a controller class is created with no arguments)") from None
        else:
            user = value
            if not (defines(type(user), "reset") and defines(type(user), "__call__")):
                raise ScenarioError(f"{where(group)}: {type(user).__name__} has no reset(model, data, "
                                    "task) or __call__(data)")
            origin = Origin(None, type(user).__qualname__, None)
        out[group] = Plugged(group, groups[group], handouts.get(group), control_dt_s, user, origin)
    return out


def sampled(q: Vec, qd: Vec, qdd: Vec, dt: float) -> Callable[[float], JointReference]:
    """A joint reference given per control tick (rows at t = 0, dt, 2 dt, ...) as a function of time: the row
    of the tick at or before t (the last one after the end)."""
    last = len(q) - 1

    def reference(t: float) -> JointReference:
        i = min(max(int(t / dt + 1e-9), 0), last)
        return JointReference(q[i].copy(), qd[i].copy(), qdd[i].copy())

    return reference


def controllers_record(scenario: Any, origins: Mapping[str, Origin]) -> dict[str, Any]:
    """For ``run.json``: each group whose controller the scenario replaced, ``"hold"`` or the user's
    controller (its file, class and the file's SHA-256, read now); ``origins`` (what ran, from the built run)
    win over the file's keys."""
    out: dict[str, Any] = {}
    for group, text in scenario.common.controllers.items():
        if text == HOLD:
            out[group] = HOLD
            continue
        path, cls = resolve_path(text, scenario.source.parent)
        try:
            digest: str | None = hashlib.sha256(path.read_bytes()).hexdigest()
        except OSError:
            digest = None
        out[group] = Origin(str(path), cls, digest).as_dict()
    out.update({group: origin.as_dict() for group, origin in origins.items()})
    return out
