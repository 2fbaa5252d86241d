"""A student's step list turned into joint-space timelines, and the controller that plays them.

Each step belongs to one arm: a TCP pose (``xyz_m`` and ``rpy``) reached in ``move_s``, a gripper command
held for ``wait_s``, or a plain wait. A move follows a straight line in Cartesian space (orientation slerped
along it) with a minimum-jerk timing: mink solves the arm's joints every ``WAYPOINT_M`` along the line, each
from the previous solution, so the whole path (not only its end) respects the joint limits and the
collision constraints, and the brick goes down vertically onto the table. Steps run one after another; a
step with ``with_previous = true`` starts together with the step before it, so both arms can move at once.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro import cache
from dezniro.errors import UnreachablePose
from dezniro.kinematics import ik as ik_module
from dezniro.kinematics.euler import rotation_from_rpy, rpy_from_rotation
from dezniro.kinematics.ik import ArmIk
from dezniro.robots.denir import ARM_JOINTS, ARMS, FINGERS, joint_qpos_indices

Vec3 = tuple[float, float, float]
FINGER_OPEN_M = 0.045  # each finger's travel: a 10 cm opening
FINGER_CLOSED_M = 0.0  # the servo aims shut; the brick stops it and the force limit sets the squeeze
WAYPOINT_M = 0.01  # IK waypoint spacing along a straight move
WAYPOINT_RAD = math.radians(3.0)  # and along a rotation


@dataclass(frozen=True)
class StepConfig:
    """One step of the sequence, exactly as a student would write it."""

    arm: Literal["left", "right"]
    xyz_m: Vec3 | None = field(default=None, metadata={"min": -10.0, "max": 10.0, "unit": "m"})
    # roll, pitch, yaw (the lab's order)
    rpy: Vec3 | None = field(default=None, metadata={"min": -7.0, "max": 7.0, "unit": "rad"})
    gripper: Literal["open", "close"] | None = None
    move_s: float = field(default=2.0, metadata={"gt": 0.0, "max": 3600.0, "unit": "s"})
    wait_s: float = field(default=0.0, metadata={"min": 0.0, "max": 3600.0, "unit": "s"})
    with_previous: bool = False
    label: str = ""

    def check(self) -> tuple[str, str] | None:
        """A step has a pose (xyz_m and rpy together), a gripper command or a wait, and only one kind."""
        has_pose = self.xyz_m is not None or self.rpy is not None
        if has_pose and (self.xyz_m is None or self.rpy is None):
            missing = "rpy" if self.rpy is None else "xyz_m"
            return missing, f"a pose needs both xyz_m and rpy; {missing} is missing"
        if has_pose and self.gripper is not None:
            return "gripper", "a step is a pose or a gripper command, not both: split it in two"
        if not has_pose and self.gripper is None and self.wait_s <= 0:
            return "arm", "the step has nothing to do: give xyz_m and rpy, a gripper command, or wait_s > 0"
        return None

    @property
    def duration_s(self) -> float:
        """How long the step lasts [s]."""
        return self.move_s if self.xyz_m is not None else self.wait_s


@dataclass(frozen=True)
class Move:
    """A move from t0 to t1 [s] through joint waypoints ``q[k]`` at path parameters ``s[k]`` in [0, 1]."""

    t0: float
    t1: float
    s: NDArray[np.float64]
    q: NDArray[np.float64]  # (k, 7)
    _slopes: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _breaks: list[float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # per segment, made once: the joint slope dq/ds, and the breakpoints as floats for bisect
        object.__setattr__(self, "_slopes", (self.q[1:] - self.q[:-1]) / (self.s[1:] - self.s[:-1])[:, None])
        object.__setattr__(self, "_breaks", self.s.tolist())

    def at(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Joint position, velocity and acceleration at time t (minimum-jerk in the path parameter)."""
        T = self.t1 - self.t0
        tau = min(1.0, max(0.0, (t - self.t0) / T))
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
        dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
        breaks = self._breaks
        k = max(min(bisect.bisect_right(breaks, s) - 1, len(breaks) - 2), 0)
        slope = self._slopes[k]
        q = self.q[k] + slope * (s - breaks[k])
        return q, slope * ds, slope * dds


@dataclass
class Timeline:
    """One arm's moves and gripper commands (t, finger target)."""

    moves: list[Move] = field(default_factory=list)
    gripper: list[tuple[float, float]] = field(default_factory=list)


def straight_move(
    ik: ArmIk, q_full: NDArray[np.float64], side: str, idx: list[int], tcp_from: tuple[NDArray[np.float64], NDArray[np.float64]],
    xyz: Vec3, rpy: Vec3,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Joint waypoints along the straight line (and slerp) from the TCP pose ``tcp_from`` to (xyz, rpy)."""
    from scipy.spatial.transform import Rotation, Slerp  # 0.39 s to import: a sequence kept on disk skips it

    p0, r0 = tcp_from
    p1, r1 = np.asarray(xyz, dtype=float), rotation_from_rpy(*rpy)
    angle = float(np.linalg.norm((Rotation.from_matrix(r0).inv() * Rotation.from_matrix(r1)).as_rotvec()))
    n = max(1, math.ceil(max(float(np.linalg.norm(p1 - p0)) / WAYPOINT_M, angle / WAYPOINT_RAD)))
    s = np.linspace(0.0, 1.0, n + 1)
    turns = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([r0, r1])))(s[1:]).as_matrix()  # one call, all of them
    q = q_full.copy()
    waypoints = [q[idx].copy()]

    for si, turn in zip(s[1:], turns):
        point = p0 + (p1 - p0) * si
        q = ik.solve(q, side, point, rpy_from_rotation(turn))
        waypoints.append(q[idx].copy())
    return s, np.array(waypoints)


def layout(steps: tuple[StepConfig, ...]) -> tuple[list[tuple[float, float]], float]:
    """Each step's (start, end) time [s] (one after another; ``with_previous`` starts with the step before),
    and the sequence's end [s]."""
    t_prev_start, t_end = 0.0, 0.0
    windows = []
    for step in steps:
        start = t_prev_start if step.with_previous else t_end
        end = start + step.duration_s
        windows.append((start, end))
        t_prev_start = start
        t_end = max(t_end, end)
    return windows, t_end


SEQUENCES = cache.DiskCache("sequence", cache.salt([Path(__file__), Path(ik_module.__file__)]))


def _packed(timelines: dict[str, Timeline]) -> dict[str, NDArray[np.float64]]:
    """Timelines as arrays, for the disk."""
    out: dict[str, NDArray[np.float64]] = {}
    for side, tl in timelines.items():
        out[f"{side}.gripper"] = np.array(tl.gripper, dtype=np.float64).reshape(-1, 2)
        for i, m in enumerate(tl.moves):
            out[f"{side}.{i}.t"], out[f"{side}.{i}.s"], out[f"{side}.{i}.q"] = np.array([m.t0, m.t1]), m.s, m.q
    return out


def _unpacked(arrays: dict[str, NDArray[np.float64]]) -> dict[str, Timeline]:
    timelines = {}
    for side in ARMS:
        moves, i = [], 0
        while f"{side}.{i}.t" in arrays:
            t0, t1 = arrays[f"{side}.{i}.t"].tolist()
            moves.append(Move(t0, t1, arrays[f"{side}.{i}.s"], arrays[f"{side}.{i}.q"]))
            i += 1
        timelines[side] = Timeline(moves, [(float(t), float(v)) for t, v in arrays[f"{side}.gripper"]])
    return timelines


def plan_sequence(
    model: mujoco.MjModel, q_start: NDArray[np.float64], steps: tuple[StepConfig, ...]
) -> tuple[dict[str, Timeline], float, list[tuple[float, float]]]:
    """Solve every pose with IK and lay the steps out in time. The answer is a pure function of the model,
    the start and the steps: it is kept on disk (``dezniro.cache``), so a sequence planned before is read
    back, the very bytes, without a solve.

    Returns:
        Each arm's timeline, the sequence's end time [s], and each step's (start, end) time.

    Raises:
        UnreachablePose: a step's pose cannot be reached (the message names the step).
    """
    key = SEQUENCES.key(cache.model_digest(model) if SEQUENCES.folder is not None else b"",
                        np.asarray(q_start, dtype=np.float64).tobytes(), repr(steps).encode())
    kept = SEQUENCES.get(key)
    if isinstance(kept, str):
        raise UnreachablePose(kept)
    windows, t_end = layout(steps)
    if kept is not None:
        try:
            return _unpacked(kept), t_end, windows
        except (KeyError, ValueError):
            pass  # an entry of another shape: plan again
    try:
        timelines, t_end, windows = _plan(model, q_start, steps)
    except UnreachablePose as err:
        SEQUENCES.put(key, str(err))
        raise
    SEQUENCES.put(key, _packed(timelines))
    return timelines, t_end, windows


def _plan(
    model: mujoco.MjModel, q_start: NDArray[np.float64], steps: tuple[StepConfig, ...]
) -> tuple[dict[str, Timeline], float, list[tuple[float, float]]]:
    ik = ArmIk(model, kept=False)  # the whole sequence is kept (plan_sequence), not each of its many solves
    q = q_start.copy()
    idx = {side: joint_qpos_indices(model, side) for side in ARMS}
    goal = {side: q[idx[side]].copy() for side in ARMS}
    scratch = mujoco.MjData(model)

    def tcp_pose(q_full: NDArray[np.float64], side: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        scratch.qpos[:] = q_full
        mujoco.mj_kinematics(model, scratch)
        site = scratch.site(f"{side}/tcp")
        return site.xpos.copy(), site.xmat.reshape(3, 3).copy()

    timelines = {side: Timeline() for side in ARMS}
    for side in ARMS:
        timelines[side].gripper.append((0.0, FINGER_OPEN_M))
    windows, t_end = layout(steps)
    for i, (step, (start, end)) in enumerate(zip(steps, windows)):
        if step.xyz_m is not None and step.rpy is not None:
            for side in ARMS:
                q[idx[side]] = goal[side]
            try:
                ik.solve(q, step.arm, step.xyz_m, step.rpy)  # the end pose first: a clear error if unreachable
                s, waypoints = straight_move(ik, q, step.arm, idx[step.arm], tcp_pose(q, step.arm), step.xyz_m,
                                             step.rpy)
            except UnreachablePose as err:
                label = f" ({step.label})" if step.label else ""
                raise UnreachablePose(f"step {i + 1}{label}: {err}") from err
            timelines[step.arm].moves.append(Move(start, end, s, waypoints))
            goal[step.arm] = waypoints[-1].copy()
        if step.gripper is not None:
            timelines[step.arm].gripper.append((start, FINGER_OPEN_M if step.gripper == "open" else FINGER_CLOSED_M))
    return timelines, t_end, windows


class ArmSequence:
    """Plays one arm's timeline through its joint position servos (the ``left_arm`` or ``right_arm`` group).

    A MuJoCo position servo applies kp (ctrl − q) − kv q̇: its damping acts against the joint's velocity, so
    following a moving reference it lags by (kv / kp) q̇, and accelerating the arm costs a further M q̈ / kp.
    Commanding ctrl = q_ref + (kv q̇_ref + [M(q) q̈_ref]_arm) / kp turns it into the tracking law
    kp (q_ref − q) + kv (q̇_ref − q̇) + M q̈_ref (gains from the model, M from MjData, read only). The arms
    hang from a static torso, so the other arm's accelerations do not enter this arm's rows of M q̈.

    ``gravity``: the arm's own gravity (and velocity-product) torques, MuJoCo's ``qfrc_bias`` at the arm's
    joints, are added to that law. An arm on a driving base needs it: there MuJoCo's body gravity
    compensation would lift the whole robot, so the arm bodies have none and the servos carry their weight
    (``dezniro.robots.denir``); at a fixed base MuJoCo compensates and this stays off.
    """

    def __init__(self, side: str, timeline: Timeline, q_home: NDArray[np.float64], gravity: bool = False) -> None:
        self.side = side
        self.timeline = timeline
        self.q_home = q_home
        self.gravity = gravity

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        act = [model.actuator(f"{self.side}/{n}").id for n in ARM_JOINTS]
        for a in act:
            if model.actuator_biastype[a] != mujoco.mjtBias.mjBIAS_AFFINE or model.actuator_biasprm[a][1] == 0:
                raise ValueError(f"ArmSequence drives joint position servos; {model.actuator(a).name} is not one")
        # position actuator: gainprm[0] = kp, biasprm = (0, -kp, -kv)
        self._kp = np.array([model.actuator_gainprm[a][0] for a in act])
        self._kv = np.array([-model.actuator_biasprm[a][2] for a in act])
        self._dofs = [int(model.jnt_dofadr[model.actuator_trnid[a][0]]) for a in act]
        self._model = model
        self._qacc = np.zeros(model.nv)
        self._tau = np.zeros(model.nv)

    def reference(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The arm's joint reference, velocity and acceleration at time t [rad, rad/s, rad/s²]."""
        current = None  # the last move that has started (moves are in time order); its end holds until the next
        for move in self.timeline.moves:
            if t < move.t0:
                break
            current = move
        if current is None:
            n = len(self.q_home)
            return self.q_home, np.zeros(n), np.zeros(n)
        return current.at(t)

    def __call__(self, data: mujoco.MjData) -> NDArray[np.float64]:
        q, qd, qdd = self.reference(data.time)
        command = self._kv * qd
        if qdd.any():  # holding (before, between and after the moves) needs no inertia term: M·0 adds zeros
            self._qacc[self._dofs] = qdd
            mujoco.mj_mulM(self._model, data, self._tau, self._qacc)
            command = command + self._tau[self._dofs]
        if self.gravity:
            command = command + data.qfrc_bias[self._dofs]
        return q + command / self._kp


class GripperSequence:
    """Plays one gripper's open and close commands (the ``left_gripper`` or ``right_gripper`` group)."""

    def __init__(self, timeline: Timeline, n_fingers: int = len(FINGERS)) -> None:
        self.timeline = timeline
        self.n = n_fingers

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self._out = np.zeros(self.n)

    def target(self, t: float) -> float:
        """Each finger's target opening at time t [m]: the last command given by then."""
        target = FINGER_OPEN_M
        for t_cmd, value in self.timeline.gripper:
            if t_cmd <= t + 1e-9:
                target = value
        return target

    def __call__(self, data: mujoco.MjData) -> NDArray[np.float64]:
        self._out[:] = self.target(data.time)
        return self._out
