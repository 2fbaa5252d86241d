"""The interaction lab's position-control tasks: pick-and-place and the brick pass (``task = "manipulate"``).

The scenario's steps are solved with mink and played by joint position servos; the brick is held by the
grippers' contact friction alone. Everything the success criteria use is measured from MuJoCo's contacts
and the brick's pose: which pads touch the brick, whether the brick touches the table or the floor,
arm-arm and arm-table contacts, where the brick ends and how upright it is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.interact.ik import UnreachablePose
from dezniro.interact.scene import (
    ARMS,
    CIRCLES_XY_M,
    BrickPose,
    build_spec,
    home_qpos,
    joint_qpos_indices,
)
from dezniro.interact.sequence import SequenceController, StepConfig, plan_sequence
from dezniro.scenario import Scenario, require_simulation_keys
from dezniro.sim.episode import Episode, simulate
from dezniro.sim.model import compile_spec, subtree_geoms
from dezniro.tasks.base import Metrics, RunContext, TaskResult

Vec2 = tuple[float, float]
# Contact flicker: a hold, or the table support, may blink for a few ticks; shorter gaps do not count.
UNSUPPORTED_GRACE_S = 0.05
LIFT_M = 0.01  # the brick counts as lifted once 1 cm above where it rested


@dataclass(frozen=True)
class BrickConfig:
    """Where the brick starts, and the seeded perturbation of its pose (uniform in ±perturb)."""

    start: Literal["blue", "red", "green"] = "blue"
    perturb_xy_m: float = field(default=0.01, metadata={"min": 0.0, "max": 0.05, "unit": "m"})
    perturb_yaw_deg: float = field(default=5.0, metadata={"min": 0.0, "max": 45.0, "unit": "deg"})


@dataclass(frozen=True)
class GoalConfig:
    """Where the brick must end, and how many times it is meant to be put down on the table (the metric `landings` must equal it)."""

    circle: Literal["blue", "red", "green"]
    placements: int = field(default=1, metadata={"min": 1})


@dataclass(frozen=True)
class ManipulateParams:
    """The manipulation task's sections of a scenario file."""

    goal: GoalConfig
    steps: tuple[StepConfig, ...] = field(metadata={"min_len": 1})
    brick: BrickConfig = BrickConfig()


def brick_pose(p: ManipulateParams, seed: int) -> BrickPose:
    """The brick's start pose: its circle's centre, perturbed by the seed (seed 0: unperturbed)."""
    x, y = CIRCLES_XY_M[p.brick.start]
    if seed == 0:
        return BrickPose(x, y, 0.0)
    rng = np.random.default_rng(seed)
    dx, dy = rng.uniform(-p.brick.perturb_xy_m, p.brick.perturb_xy_m, 2)
    yaw = math.radians(float(rng.uniform(-p.brick.perturb_yaw_deg, p.brick.perturb_yaw_deg)))
    return BrickPose(x + float(dx), y + float(dy), yaw)


def _debounce(flags: NDArray[np.bool_], ticks: int) -> NDArray[np.bool_]:
    """Fill gaps shorter than ``ticks`` in a boolean series (contact flicker)."""
    out = flags.copy()
    idx = np.flatnonzero(flags)
    for a, b in zip(idx[:-1], idx[1:]):
        if 1 < b - a <= ticks:
            out[a:b] = True
    return out


class ManipulateTask:
    """``task = "manipulate"``."""

    name: ClassVar[str] = "manipulate"
    Params: ClassVar[type] = ManipulateParams

    def validate(self, scenario: Scenario) -> None:
        require_simulation_keys(scenario)

    def metric_names(self, scenario: Scenario) -> set[str]:
        names = {
            "brick_target_error_m", "brick_tilt_deg", "brick_upside_down", "brick_final_z_m", "lifts", "landings", "drops",
            "unsupported_s", "brick_touched_floor", "arm_arm_contacts", "arm_table_contacts",
            "duration_s", "sequence_s", "both_held_s", "left_touches_after_handover", "right_holds_at_end",
            "unreachable",
        }
        names |= {f"peak_torque_{side}_{j}_Nm" for side in ARMS for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")}
        return names

    def episode(self, scenario: Scenario) -> tuple[Episode, float]:
        """Build the world, solve the sequence, and wire the contact probes."""
        p: ManipulateParams = scenario.params
        spec = build_spec(brick_pose(p, scenario.common.seed))
        model = compile_spec(spec)
        data = mujoco.MjData(model)
        data.qpos[:] = home_qpos(model)
        mujoco.mj_forward(model, data)
        idx = {side: joint_qpos_indices(model, side) for side in ARMS}
        q_home = {side: data.qpos[idx[side]].copy() for side in ARMS}
        timelines, t_end, _ = plan_sequence(model, data.qpos.copy(), p.steps)
        controller = SequenceController(timelines, q_home)
        brick = [model.geom("brick").id]
        arms = {side: subtree_geoms(model, f"{side}/s0") for side in ARMS}
        watch: dict[str, tuple[Sequence[int], Sequence[int]]] = {
            "left_pad_left": ([model.geom("left/pad_left").id], brick),
            "left_pad_right": ([model.geom("left/pad_right").id], brick),
            "right_pad_left": ([model.geom("right/pad_left").id], brick),
            "right_pad_right": ([model.geom("right/pad_right").id], brick),
            "brick_table": (brick, [model.geom("table_top").id]),
            "brick_floor": (brick, [model.geom("floor").id]),
            "arm_arm": (arms["left"], arms["right"]),
            "arm_table": (arms["left"] + arms["right"], [model.geom("table_top").id]),
        }
        episode = Episode(spec, model, data, controller, log_sites=("brick", "left/tcp", "right/tcp"),
                          log_bodies=("brick",), watch_contacts=watch)
        return episode, t_end

    def run(self, scenario: Scenario, ctx: RunContext) -> TaskResult:
        c = scenario.common
        p: ManipulateParams = scenario.params
        try:
            episode, t_end = self.episode(scenario)
        except UnreachablePose as err:
            # The scenario fails before anything moves: reporting a pose the arm cannot take, rather than
            # driving it somewhere else.
            metrics: Metrics = {"unreachable": True}
            return TaskResult(metrics=metrics, hint=str(err), summary=f"unreachable pose: {err}")
        video_path = ctx.out_dir / "video.mp4" if ctx.video else None
        log, _ = simulate(episode, c.duration_s, c.control_dt_s, video_path, c.video, ctx.progress)
        arrays = log.arrays()
        metrics = self.measure(episode.model, arrays, p, c.control_dt_s)
        metrics["sequence_s"] = round(t_end, 9)
        metrics["unreachable"] = False
        forces = self._peak_torques(episode.model, log)
        metrics.update(forces)
        summary = (f"brick ends {float(metrics['brick_target_error_m']) * 100:.1f} cm from {p.goal.circle}, "  # type: ignore[arg-type]
                   f"tilted {float(metrics['brick_tilt_deg']):.1f}°; lifts {metrics['lifts']}, "  # type: ignore[arg-type]
                   f"landings {metrics['landings']}; arm contacts {metrics['arm_arm_contacts']} arm-arm, "
                   f"{metrics['arm_table_contacts']} arm-table")
        return TaskResult(metrics=metrics, arrays=arrays, spec=episode.spec, summary=summary)

    @staticmethod
    def _peak_torques(model: mujoco.MjModel, log: Any) -> Metrics:
        """Peak joint torques [N·m] (servo plus gravity compensation), from MuJoCo's forward dynamics of the
        logged states."""
        from dezniro.sim.observers import STATE_SPEC

        scratch = mujoco.MjData(model)
        dofs = {(side, j): int(model.jnt_dofadr[model.joint(f"{side}/{j}").id])
                for side in ARMS for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")}
        peak = dict.fromkeys(dofs, 0.0)
        for i in range(0, log.n, 5):  # every 5th tick is enough for a peak of smooth moves
            mujoco.mj_setState(model, scratch, log.states[i], STATE_SPEC)
            mujoco.mj_forward(model, scratch)
            for key, dof in dofs.items():
                peak[key] = max(peak[key], abs(float(scratch.qfrc_actuator[dof])))
        return {f"peak_torque_{side}_{j}_Nm": v for (side, j), v in peak.items()}

    @staticmethod
    def measure(model: mujoco.MjModel, arrays: dict[str, NDArray[Any]], p: ManipulateParams, dt: float) -> Metrics:
        """The task metrics from the logged contacts and brick pose."""
        grace = max(1, round(UNSUPPORTED_GRACE_S / dt))
        held = {side: _debounce((arrays[f"contacts/{side}_pad_left"] > 0) & (arrays[f"contacts/{side}_pad_right"] > 0),
                                grace) for side in ARMS}
        any_held = held["left"] | held["right"]
        on_table = _debounce(arrays["contacts/brick_table"] > 0, grace)
        pos = arrays["pos/brick"]
        # A lift: the brick rises LIFT_M above where it rested; it ends at the next table contact, which is
        # a landing if a gripper holds the brick then (a placement) and a drop if none does.
        lifts = landings = drops = 0
        lifted = False
        rest_z = float(pos[0, 2])
        for z, table, holding in zip(pos[:, 2], on_table, any_held):
            if not lifted and z > rest_z + LIFT_M:
                lifted, lifts = True, lifts + 1
            elif lifted and table:
                lifted = False
                landings += int(holding)
                drops += int(not holding)
                rest_z = float(z)
        unsupported = ~on_table & ~any_held
        quat = arrays["quat/brick"][-1]
        w, x, y, z = quat
        up = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
        # Upright: the brick's long axis vertical, whichever end is down (the pass turns it end over end).
        tilt = math.degrees(math.acos(min(1.0, abs(float(up[2])))))
        both = held["left"] & held["right"]
        metrics: Metrics = {
            "brick_target_error_m": float(np.linalg.norm(pos[-1, :2] - np.array(CIRCLES_XY_M[p.goal.circle]))),
            "brick_tilt_deg": tilt,
            "brick_upside_down": bool(up[2] < 0),
            "brick_final_z_m": float(pos[-1, 2]),
            "lifts": lifts,
            "landings": landings,
            "drops": drops,
            "unsupported_s": float(unsupported.sum() * dt),
            "brick_touched_floor": bool((arrays["contacts/brick_floor"] > 0).any()),
            "arm_arm_contacts": int(arrays["contacts/arm_arm"].max()),
            "arm_table_contacts": int(arrays["contacts/arm_table"].max()),
            "duration_s": round(float(arrays["time"][-1]), 9),
            "both_held_s": float(both.sum() * dt),
            "right_holds_at_end": bool(held["right"][-1]),
        }
        if both.any():
            last_both = int(np.flatnonzero(both)[-1])
            left_touch = (arrays["contacts/left_pad_left"] > 0) | (arrays["contacts/left_pad_right"] > 0)
            metrics["left_touches_after_handover"] = bool(left_touch[last_both + grace + 1:].any())
        else:
            metrics["left_touches_after_handover"] = None
        return metrics
