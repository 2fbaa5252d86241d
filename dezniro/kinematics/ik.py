"""Solve an arm's joint angles for a TCP pose with mink (differential IK iterated to convergence).

Tasks: the TCP frame (position and orientation) and a light posture task towards the arm's current
configuration; limits: joint ranges and collision avoidance between the two arms and between each arm and
the table. Only the chosen arm's joints move (the other arm and the brick are frozen). A pose that the arm
cannot reach within tolerance raises UnreachablePose with the residuals, instead of moving somewhere else.

A solve is a pure function of the model, the start configuration and the pose, so its answer is kept on
disk (``dezniro.cache``) under the SHA-256 of exactly those inputs and of this solver (its source, mink's and
MuJoCo's versions): a scenario run again reads its joint angles, the very bytes mink gave, instead of
importing mink (0.43 s with qpsolvers and scipy.sparse) and iterating its QPs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro import cache
from dezniro.errors import UnreachablePose
from dezniro.kinematics.euler import rotation_from_rpy
from dezniro.names import subtree_geoms
from dezniro.robots.denir import ARMS, joint_dof_indices

POSITION_TOLERANCE_M = 1e-4  # 0.1 mm: the servos, not the solver, should set the placing error
ORIENTATION_TOLERANCE_RAD = math.radians(0.1)
MAX_ITERATIONS = 600
IK_DT_S = 0.05  # mink's integration step per iteration (a solver step, not simulated time)


class _MinkIk:
    """mink's IK for both arms of one model, on its own Configuration (never the simulation's data)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        import mink  # here, not at the module's import: a cached solve never needs it

        self._mink = mink
        self.model = model
        self.configuration = mink.Configuration(model)
        table = [model.geom("table_top").id]
        arm_geoms = {side: subtree_geoms(model, f"{side}/s0") for side in ARMS}
        self._limits: list[Any] = [
            mink.ConfigurationLimit(model),
            mink.CollisionAvoidanceLimit(
                model,
                geom_pairs=[(arm_geoms["left"], arm_geoms["right"]), (arm_geoms["left"], table),
                            (arm_geoms["right"], table)],
                minimum_distance_from_collisions=0.02,
                collision_detection_distance=0.1,
            ),
        ]
        self._dofs = {side: joint_dof_indices(model, side) for side in ARMS}
        # The tasks, made once (a PostureTask's constructor scans the model's joints: ~0.2 ms a solve);
        # each solve sets their targets.
        self._tcp = {side: mink.FrameTask(f"{side}/tcp", "site", position_cost=1.0, orientation_cost=0.5)
                     for side in ARMS}
        self._posture = mink.PostureTask(model, cost=1e-3)
        self._freeze = {}
        for side in ARMS:
            frozen = [d for other, dofs in self._dofs.items() if other != side for d in dofs]
            frozen += [d for d in range(model.nv) if d not in self._dofs[side] and d not in frozen]
            self._freeze[side] = [mink.DofFreezingTask(model, dof_indices=frozen)]

    def solve(
        self, q: NDArray[np.float64], side: str, xyz: Sequence[float], rpy: Sequence[float]
    ) -> NDArray[np.float64]:
        """As ``ArmIk.solve``, by mink."""
        mink = self._mink
        cfg = self.configuration
        cfg.update(q.copy())
        target = mink.SE3.from_rotation_and_translation(
            mink.SO3.from_matrix(rotation_from_rpy(*rpy)), np.asarray(xyz, dtype=float)
        )
        tcp, posture, constraints = self._tcp[side], self._posture, self._freeze[side]
        tcp.set_target(target)
        posture.set_target(q.copy())
        for _ in range(MAX_ITERATIONS):
            try:
                vel = mink.solve_ik(cfg, [tcp, posture], IK_DT_S, "daqp", damping=1e-3, limits=self._limits,
                                    constraints=constraints)
            except mink.NoSolutionFound as qp:  # the QP is infeasible here (e.g. at a joint limit)
                raise UnreachablePose(
                    f"{side} arm cannot reach xyz = [{', '.join(f'{v:g}' for v in xyz)}] m with rpy = "
                    f"[{', '.join(f'{v:g}' for v in rpy)}] rad: mink's IK has no solution ({qp})") from None
            cfg.integrate_inplace(vel, IK_DT_S)
            err = tcp.compute_error(cfg)
            if np.linalg.norm(err[:3]) < POSITION_TOLERANCE_M and np.linalg.norm(err[3:]) < ORIENTATION_TOLERANCE_RAD:
                return cfg.q.copy()
        err = tcp.compute_error(cfg)
        raise UnreachablePose(
            f"{side} arm cannot reach xyz = [{', '.join(f'{v:g}' for v in xyz)}] m with rpy = "
            f"[{', '.join(f'{v:g}' for v in rpy)}] rad: residual {np.linalg.norm(err[:3]) * 100:.1f} cm and "
            f"{math.degrees(float(np.linalg.norm(err[3:]))):.1f}° after {MAX_ITERATIONS} iterations"
        )


SOLVER = cache.salt([Path(__file__)])  # what an answer depends on besides the model and the inputs


class ArmIk:
    """IK for both arms of one model (mink's, see ``_MinkIk``), its answers kept on disk (``dezniro.cache``)."""

    def __init__(self, model: mujoco.MjModel, kept: bool = True) -> None:
        """``kept`` off: every solve is mink's (for a caller that keeps its whole answer itself)."""
        self.model = model
        self.cache = cache.DiskCache("ik", SOLVER, enabled=kept)
        self._model: bytes | None = None  # the model's digest, made by the first solve that keeps its answer
        self._solver: _MinkIk | None = None

    def solve(
        self, q: NDArray[np.float64], side: str, xyz: Sequence[float], rpy: Sequence[float]
    ) -> NDArray[np.float64]:
        """The full qpos with ``side``'s joints moved so its TCP reaches ``xyz`` [m] at ``rpy`` [rad].

        Raises:
            UnreachablePose: the residual stays above 0.1 mm or 0.1° after the iterations.
        """
        if self._model is None and self.cache.folder is not None:
            self._model = cache.model_digest(self.model)
        key = self.cache.key(self._model or b"", np.asarray(q, dtype=np.float64).tobytes(), side.encode(),
                             np.asarray(xyz, dtype=np.float64).tobytes(), np.asarray(rpy, dtype=np.float64).tobytes())
        hit = self.cache.get(key)
        if isinstance(hit, str):
            raise UnreachablePose(hit)
        if hit is not None and hit.get("q") is not None and hit["q"].shape == (self.model.nq,):
            return hit["q"]
        if self._solver is None:
            self._solver = _MinkIk(self.model)
        try:
            answer = self._solver.solve(q, side, xyz, rpy)
        except UnreachablePose as err:
            self.cache.put(key, str(err))
            raise
        self.cache.put(key, {"q": answer})
        return answer
