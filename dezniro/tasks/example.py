"""An example task to copy (``task = "example-hold"``): the 3-link arm holds a pose with a joint PD.

A task is one class: its keys (``Params``, a frozen dataclass; every number has a range and a unit), its
metrics (``Metrics``, a frozen ``MetricsRecord``: the fields are the metric names), ``build`` (model,
episode, controller, logger, and the state ``measure`` needs) and a pure ``measure`` (metrics from the log).
The runner validates, runs, records the video, judges ``[[success]]`` and writes the results. Register the
class in ``dezniro/tasks/__init__.py``; ``scenarios/example-hold.toml`` runs it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from dezniro.control.joint_trajectory import JointTrajectoryController
from dezniro.control.pid import MAX_KD, MAX_KP, PidGains
from dezniro.control.plugin import Handout, sampled
from dezniro.metrics.record import MetricsRecord, family
from dezniro.scenario import Scenario
from dezniro.scenes.asset import ModelConfig, build_spec
from dezniro.sim.episode import Episode
from dezniro.sim.observers import TrajectoryLogger
from dezniro.tasks.base import Arrays, Built, Measured, RowRun, SimulatedTask, SimulationParams, compile_checked

JOINTS = ("q0", "q1", "q2")
Vec3 = tuple[float, float, float]


@dataclass(frozen=True, kw_only=True)
class HoldParams(SimulationParams):
    """``duration_s``, ``control_dt_s``, ``[physics]`` and ``[video]`` (every simulating task's), the model,
    the pose to hold and the PD's gains (no integral, no gravity compensation)."""

    model: ModelConfig
    pose_rad: Vec3 = field(metadata={"min": -3.2, "max": 3.2, "unit": "rad"})
    kp: Vec3 = field(metadata={"min": 0.0, "max": MAX_KP, "unit": "N·m/rad"})
    kd: Vec3 = field(metadata={"min": 0.0, "max": MAX_KD, "unit": "N·m·s/rad"})


@dataclass(frozen=True)
class HoldMetrics(MetricsRecord):
    """Each joint's error from the pose at the end [rad] (gravity's droop, τ_g / Kp), the largest of them."""

    droop_max_rad: float
    droop_rad: Mapping[str, float] = family("droop_{}_rad")


class HoldTask(SimulatedTask[HoldParams, None, HoldMetrics], name="example-hold"):
    """``task = "example-hold"``."""

    def build(self, scenario: Scenario[HoldParams]) -> Built[None]:
        p = scenario.params
        spec = build_spec(p.model)
        model = compile_checked(spec, scenario, p.control_dt_s)  # [physics] applied, control period checked
        n = round(p.duration_s / p.control_dt_s) + 1
        pose, still = np.tile(p.pose_rad, (n, 1)), np.zeros((n, len(JOINTS)))
        pd = JointTrajectoryController(pose, still, still, PidGains(p.kp, (0.0,) * 3, p.kd, (0.0,) * 3), p.control_dt_s)

        def initial_state(model: mujoco.MjModel, data: mujoco.MjData, seed: int) -> None:
            data.qpos[:] = p.pose_rad  # at rest in the pose: what moves it is gravity

        logger = TrajectoryLogger(sites=("ee",))
        episode = Episode(model, mujoco.MjData(model), p.duration_s, p.control_dt_s, initial_state, [logger],
                          groups={"arm": JOINTS})
        # a controller of the user's in the arm group is handed this reference (dezniro.control.plugin)
        handout = Handout(reference=sampled(pose, still, still, p.control_dt_s))
        return Built(spec, episode, {"arm": pd}, logger, None, handouts={"arm": handout})

    def measure(self, params: HoldParams, state: None, log: Arrays,
                baselines: Sequence[RowRun] = ()) -> Measured[HoldMetrics]:
        droop = {j: float(params.pose_rad[k] - log["qpos"][-1, k]) for k, j in enumerate(JOINTS)}
        return Measured(HoldMetrics(max(abs(d) for d in droop.values()), droop))

    def summary(self, params: HoldParams, metrics: HoldMetrics) -> str:
        return f"the arm holds the pose within {metrics.droop_max_rad * 1000:.1f} mrad"
