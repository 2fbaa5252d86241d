"""The arm's DH kinematics, IK and Jacobian against independent oracles: MuJoCo, scipy, finite differences."""

import math

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dezniro.errors import UnreachablePose
from dezniro.kinematics.arm3 import Arm3
from dezniro.kinematics.dh import DHRow, dh_matrix, forward_kinematics

ARM = Arm3()
RNG_SEED = 7


def _site(model, data, q):
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    return data.site_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee")].copy()


def test_dh_matrix_is_rx_tx_rz_tz():
    """Craig's T = Rx(alpha) Tx(a) Rz(theta) Tz(d), built independently with scipy rotations."""
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(50):
        d, theta, a, alpha = rng.uniform(-2, 2, 4)

        def hom(rot=None, trans=(0, 0, 0)):
            t = np.eye(4)
            if rot is not None:
                t[:3, :3] = rot.as_matrix()
            t[:3, 3] = trans
            return t

        expected = (
            hom(Rotation.from_euler("x", alpha))
            @ hom(trans=(a, 0, 0))
            @ hom(Rotation.from_euler("z", theta))
            @ hom(trans=(0, 0, d))
        )
        np.testing.assert_allclose(dh_matrix(d, theta, a, alpha), expected, atol=1e-12)


def test_prismatic_joint_adds_to_d():
    table = [
        DHRow(d=0.5, theta=0.0, a=0.0, alpha=0.0, kind="p"),
        DHRow(d=0.0, theta=0.0, a=1.0, alpha=0.0, kind="r"),
        DHRow(d=0.0, theta=0.0, a=1.0, alpha=0.0, kind="f"),
    ]
    t = forward_kinematics(table, [0.25, math.pi / 2])
    np.testing.assert_allclose(t[:3, 3], [1.0, 1.0, 0.75], atol=1e-12)


def test_fk_matches_mujoco_site(arm_model):
    data = mujoco.MjData(arm_model)
    rng = np.random.default_rng(RNG_SEED)
    qs = rng.uniform(-math.pi, math.pi, (200, 3))
    for q, batch in zip(qs, ARM.fk_many(qs)):
        site = _site(arm_model, data, q)
        assert np.abs(ARM.fk_dh(q) - site).max() < 1e-9
        assert np.abs(ARM.fk(q) - site).max() < 1e-9
        assert np.abs(batch - site).max() < 1e-9


def test_workspace_shell():
    assert ARM.r_min == 0.0 and ARM.r_max == 2.0
    assert ARM.in_workspace([2, 0, 1]) and ARM.in_workspace([0, 0, 3]) and ARM.in_workspace([0, 0, 1])
    assert not ARM.in_workspace([2.001, 0, 1]) and not ARM.in_workspace([0, 0, 3.01])
    short = Arm3(l0=1.0, l1=1.0, l2=0.4)
    assert not short.in_workspace([0.5, 0, 1]) and short.in_workspace([0.6, 0, 1])


def _reachable_targets(rng, n):
    out = []
    while len(out) < n:
        p = rng.uniform(-2, 2, 3) + [0, 0, 1]
        if 0.05 < np.linalg.norm(p - ARM.shoulder) < 1.999:
            out.append(p)
    return out


def test_ik_round_trip_every_solution(arm_model):
    data = mujoco.MjData(arm_model)
    rng = np.random.default_rng(RNG_SEED)
    for target in _reachable_targets(rng, 200):
        solutions = ARM.ik(target)
        assert len(solutions) == 4
        for q in solutions:
            np.testing.assert_allclose(_site(arm_model, data, q), target, atol=1e-9)
        assert len({tuple(np.round(q, 9)) for q in solutions}) == 4, "solutions must be distinct"


@pytest.mark.parametrize(
    "target", [[2, 0, 1], [0, 0, 3], [0, 0, -1], [-2, 0, 1], [math.sqrt(2), math.sqrt(2), 1], [0, 0, 1]]
)
def test_ik_on_the_workspace_boundary(arm_model, target):
    data = mujoco.MjData(arm_model)
    solutions = ARM.ik(target)
    assert solutions
    for q in solutions:
        np.testing.assert_allclose(_site(arm_model, data, q), target, atol=1e-9)


def test_ik_on_the_shell_returns_each_solution_once():
    assert len(ARM.ik([2, 0, 1])) == 2  # elbow up and down coincide: only q0 and q0 + pi


@pytest.mark.parametrize("target", [[2.01, 0, 1], [0, 0, 3.5], [3, 3, 3]])
def test_unreachable_target_raises_naming_target_and_radii(target):
    with pytest.raises(UnreachablePose) as info:
        ARM.ik(target)
    message = str(info.value)
    assert f"{target[0]:g}" in message and "r_min = 0 m" in message and "r_max = 2 m" in message


def test_jacobian_matches_mujoco_and_finite_differences(arm_model):
    data = mujoco.MjData(arm_model)
    site = mujoco.mj_name2id(arm_model, mujoco.mjtObj.mjOBJ_SITE, "ee")
    rng = np.random.default_rng(RNG_SEED)
    eps = 1e-6
    for q in rng.uniform(-math.pi, math.pi, (100, 3)):
        data.qpos[:] = q
        mujoco.mj_forward(arm_model, data)
        jacp = np.zeros((3, arm_model.nv))
        mujoco.mj_jacSite(arm_model, data, jacp, None, site)
        analytic = ARM.jacobian(q)
        np.testing.assert_allclose(analytic, jacp, atol=1e-9)
        fd = np.column_stack([(ARM.fk(q + eps * e) - ARM.fk(q - eps * e)) / (2 * eps) for e in np.eye(3)])
        np.testing.assert_allclose(analytic, fd, atol=1e-7)
