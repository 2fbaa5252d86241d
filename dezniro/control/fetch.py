"""DE NIRO as one mobile manipulator: drive to the table, dock, then pass the brick from where the base stopped.

One controller per actuator group, as everywhere; what ties them is the docking, which each reads from the
simulation state alone:

- ``Docking``: the base is docked from the first control tick at which it has been at rest (slower than
  ``REST_M_S`` and ``REST_RAD_S``) within the tolerances of the pose it aims for for ``DWELL_S``. Every
  controller asks it; it latches that tick's time.
- ``DockingDrive`` (the ``base`` group): pure pursuit along the planned path, whose last segment is the
  straight approach to the docking pose; within the pursuit's goal tolerance of it, it turns on the spot to
  the docking heading, then creeps straight along that heading to close the error along it (pure pursuit
  stops short by up to its tolerance), and stops. The error across the heading stays: the arms take it.
- ``PassPlan``: at the docking tick it reads where the base really stopped and solves the brick pass for it:
  the steps' poses are in the table's frame, so they become world poses through the table's placement, and
  mink solves them for the arms of the robot as MuJoCo has it then (its base's measured position, heading
  and tilt). First each arm moves from its tuck to Baxter's neutral pose (``untuck_s``, in joint space),
  then the steps play as in the table scene, from there.
- ``FetchGroup`` (each arm and gripper, ``fetch_arm``/``fetch_gripper``): hold the tuck (open) until the
  plan exists, then play it. The arms' weight is carried through their joints: gravity feed-forward on the position servos
  (``ArmSequence(gravity=True)``), never a force on the bodies that would lift the robot.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Protocol

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.control.pure_pursuit import PurePursuit, PursuitParams
from dezniro.errors import UnreachablePose
from dezniro.control.sequence import ArmSequence, GripperSequence, Move, StepConfig, Timeline, plan_sequence
from dezniro.kinematics.euler import rotation_from_rpy, rpy_from_rotation
from dezniro.kinematics.pose2 import Pose2
from dezniro.robots.denir import ARMS, joint_qpos_indices

REST_M_S = 0.005  # the base is at rest below this speed [m/s] ...
REST_RAD_S = 0.01  # ... and this yaw rate [rad/s] ...
DWELL_S = 0.3  # ... for this long, within the tolerances, without a break [s]
ALIGN_GAIN_1_S = 2.0  # turning on the spot: yaw rate = gain × heading error [1/s], at least ALIGN_MIN ...
ALIGN_MIN_RAD_S = 0.05  # (slower, the wheels' rolling resistance holds the base still) [rad/s] ...
ALIGN_DONE_RAD = math.radians(0.3)  # ... until the heading is within this of the docking heading
CREEP_GAIN_1_S, CREEP_MIN_M_S, CREEP_MAX_M_S = 1.0, 0.01, 0.05  # then along it: speed = gain × error ...
CREEP_DONE_M = 0.003  # ... until it is within this [m]


def base_pose(data: mujoco.MjData, qadr: int) -> Pose2:
    """The base's pose in the floor's plane from its free joint (qpos address ``qadr``)."""
    x, y, _, w, qx, qy, qz = data.qpos[qadr:qadr + 7].tolist()
    return Pose2(x, y, math.atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz)))


def wrap(angle: float) -> float:
    """An angle in (−π, π] [rad]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def settled(time_s: float, pose: Pose2, speed_m_s: float, yaw_rate_rad_s: float, aim: Pose2, tolerance_m: float,
            tolerance_rad: float, since_s: float | None) -> tuple[bool, float | None]:
    """One tick of the docking rule: whether the base has docked, and since when it has been at rest within
    the tolerances (None: it is not). ``Docking`` and the measurement both step it, tick by tick."""
    near = math.hypot(pose.x_m - aim.x_m, pose.y_m - aim.y_m) <= tolerance_m
    facing = abs(wrap(pose.yaw_rad - aim.yaw_rad)) <= tolerance_rad
    if not (speed_m_s < REST_M_S and abs(yaw_rate_rad_s) < REST_RAD_S and near and facing):
        return False, None
    since = time_s if since_s is None else since_s
    return time_s - since >= DWELL_S - 1e-9, since


class Docking:
    """When the base docked (``settled``, tick by tick from the state); None until then."""

    def __init__(self, aim: Pose2, tolerance_m: float, tolerance_rad: float, joint: str = "base/root") -> None:
        self.aim, self.tolerance_m, self.tolerance_rad, self.joint = aim, tolerance_m, tolerance_rad, joint
        self.docked_s: float | None = None
        self._checked_s = -math.inf
        self._since: float | None = None

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        joint = model.joint(self.joint)
        self._qadr, self._dadr = int(joint.qposadr[0]), int(joint.dofadr[0])
        self.docked_s, self._checked_s, self._since = None, -math.inf, None

    def docked(self, data: mujoco.MjData) -> bool:
        """Whether the base has docked by this tick (asked by every group's controller, decided once a tick)."""
        if self.docked_s is None and data.time > self._checked_s:
            self._checked_s = float(data.time)
            v = data.qvel
            done, self._since = settled(float(data.time), base_pose(data, self._qadr),
                                        math.hypot(v[self._dadr], v[self._dadr + 1]), float(v[self._dadr + 5]),
                                        self.aim, self.tolerance_m, self.tolerance_rad, self._since)
            if done:
                self.docked_s = float(data.time)
        return self.docked_s is not None


class DockingDrive:
    """The base: pure pursuit along ``path`` (ending at the docking position, its last segment along the
    docking heading), then a turn on the spot to the docking heading, a creep along it to the docking
    position's line across it, then wheels at rest."""

    def __init__(self, path: NDArray[np.float64], params: PursuitParams, plan: PassPlan,
                 joint: str = "base/root") -> None:
        self.pursuit = PurePursuit(path, params, joint=joint)
        self.aim, self.plan, self.joint = plan.docking.aim, plan, joint

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.pursuit.reset(model, data)
        self.plan.reset(model, data)
        self._qadr = int(model.joint(self.joint).qposadr[0])
        self._arrived = self._aligned = False
        p = self.pursuit.params
        self._wheel_per_rad_s = p.track_m / 2 / p.wheel_radius_m

    def __call__(self, data: mujoco.MjData) -> list[float]:
        self.plan.update(data)  # the pass is solved at the docking tick, whichever groups run it
        pose = base_pose(data, self._qadr)
        if not self._arrived:
            self._arrived = math.hypot(self.aim.x_m - pose.x_m, self.aim.y_m - pose.y_m) \
                <= self.pursuit.params.goal_tolerance_m
        if not self._arrived:
            return self.pursuit(data)
        error = wrap(self.aim.yaw_rad - pose.yaw_rad)
        if not self._aligned:
            self._aligned = abs(error) < ALIGN_DONE_RAD
        if not self._aligned:
            turn = math.copysign(min(0.5, max(ALIGN_MIN_RAD_S, ALIGN_GAIN_1_S * abs(error))), error) \
                * self._wheel_per_rad_s
            return self.pursuit.ramp([-turn, turn], data)
        along = (self.aim.x_m - pose.x_m) * math.cos(self.aim.yaw_rad) \
            + (self.aim.y_m - pose.y_m) * math.sin(self.aim.yaw_rad)
        speed = 0.0 if abs(along) < CREEP_DONE_M else \
            math.copysign(min(CREEP_MAX_M_S, max(CREEP_MIN_M_S, CREEP_GAIN_1_S * abs(along))), along)
        turn = ALIGN_GAIN_1_S * error * self._wheel_per_rad_s  # holding the heading while it creeps
        wheel = speed / self.pursuit.params.wheel_radius_m
        return self.pursuit.ramp([wheel - turn, wheel + turn], data)


def world_steps(steps: Sequence[StepConfig], table: Pose2) -> tuple[StepConfig, ...]:
    """The steps' poses, written in the table's frame, as world poses through the table's placement."""
    out = []
    turn = table.rotation()
    for step in steps:
        if step.xyz_m is None or step.rpy is None:
            out.append(step)
            continue
        x, y, z = (float(v) for v in table.apply(np.array(step.xyz_m)))
        roll, pitch, yaw = rpy_from_rotation(turn @ rotation_from_rpy(*step.rpy))
        out.append(dataclasses.replace(step, xyz_m=(x, y, z), rpy=(float(roll), float(pitch), float(yaw))))
    return tuple(out)


def shifted(timeline: Timeline, dt: float) -> Timeline:
    """A timeline ``dt`` [s] later."""
    return Timeline([Move(m.t0 + dt, m.t1 + dt, m.s, m.q) for m in timeline.moves],
                    [(t + dt, v) for t, v in timeline.gripper])


class PassPlan:
    """The brick pass, solved once, at the docking tick, for the robot as it stands then.

    ``timelines`` (per arm: the untuck, then the steps), ``start_s`` (the steps' start) and ``end_s`` (the
    sequence's end) exist from then; where a step cannot be reached from where the base stopped,
    ``unreachable`` says which and the arms stay tucked (a result of the run, not an error of the file).
    ``q_tuck`` and ``q_home`` are the whole model's qpos with both arms tucked and in Baxter's neutral pose
    (the other joints as in the reference configuration). Every controller of the run resets it (and the
    docking) at the episode's reset, so it holds whichever of them a user's controller replaces.
    """

    def __init__(self, model: mujoco.MjModel, docking: Docking, steps: Sequence[StepConfig], table: Pose2,
                 q_tuck: NDArray[np.float64], q_home: NDArray[np.float64], untuck_s: float) -> None:
        self.model, self.docking, self.table = model, docking, table
        self.steps = world_steps(steps, table)
        self.q_tuck, self.q_home, self.untuck_s = q_tuck, q_home, untuck_s
        self.idx = {side: joint_qpos_indices(model, side) for side in ARMS}
        self.timelines: dict[str, Timeline] | None = None
        self.start_s = self.end_s = math.nan
        self.unreachable: str | None = None

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Not docked and nothing solved (a new episode)."""
        self.docking.reset(model, data)
        self.timelines, self.unreachable = None, None
        self.start_s = self.end_s = math.nan

    def update(self, data: mujoco.MjData) -> None:
        """Solve the pass at the first tick the base is docked.

        A step that cannot be reached leaves ``unreachable`` set and nothing solved.
        """
        if self.timelines is not None or self.unreachable is not None or not self.docking.docked(data):
            return
        q = data.qpos.copy()  # the base where it really stopped, the brick where it really is
        for side in ARMS:
            q[self.idx[side]] = self.q_home[self.idx[side]]
        # An open finger rests a few µm past its limit, pressed there by its servo against its own weight
        # (nothing compensates gravity on a driving base): the IK starts from inside the limits.
        m = self.model
        for j in np.flatnonzero(m.jnt_limited):
            if int(m.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                a = m.jnt_qposadr[j]
                q[a] = min(max(q[a], m.jnt_range[j][0]), m.jnt_range[j][1])
        try:
            timelines, t_end, _ = plan_sequence(self.model, q, self.steps)
        except UnreachablePose as err:
            self.unreachable = str(err)
            return
        t_dock = float(data.time)
        self.start_s = t_dock + self.untuck_s
        self.end_s = self.start_s + t_end
        out = {}
        for side in ARMS:
            idx = self.idx[side]
            untuck = Move(t_dock, self.start_s, np.array([0.0, 1.0]),
                          np.stack([self.q_tuck[idx], self.q_home[idx]]))
            later = shifted(timelines[side], self.start_s)
            out[side] = Timeline([untuck, *later.moves], later.gripper)
        self.timelines = out


class Playing(Protocol):
    """What ``FetchGroup`` plays: an ``ArmSequence`` or a ``GripperSequence``."""

    timeline: Timeline

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None: ...

    def __call__(self, data: mujoco.MjData) -> NDArray[np.float64]: ...


class FetchGroup:
    """One arm or gripper group: ``sequence`` with an empty timeline (the arm holds its tuck, the gripper
    stays open) until the pass is solved, then with its side's timeline."""

    def __init__(self, side: str, plan: PassPlan, sequence: Playing) -> None:
        self.side, self.plan, self.sequence = side, plan, sequence

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.plan.reset(model, data)
        self.sequence.timeline = Timeline()
        self.sequence.reset(model, data)

    def __call__(self, data: mujoco.MjData) -> NDArray[np.float64]:
        self.plan.update(data)
        if self.plan.timelines is not None and self.sequence.timeline is not self.plan.timelines[self.side]:
            self.sequence.timeline = self.plan.timelines[self.side]
        return self.sequence(data)


def fetch_arm(side: str, plan: PassPlan) -> FetchGroup:
    """An arm (``left_arm``/``right_arm``) through its position servos, its gravity fed forward."""
    return FetchGroup(side, plan, ArmSequence(side, Timeline(), plan.q_tuck[plan.idx[side]].copy(), gravity=True))


def fetch_gripper(side: str, plan: PassPlan) -> FetchGroup:
    """A gripper (``left_gripper``/``right_gripper``)."""
    return FetchGroup(side, plan, GripperSequence(Timeline()))
