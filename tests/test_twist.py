"""The velocity lab's maths against independent oracles: scipy's Rotation and MuJoCo's quaternion functions,
MuJoCo's Jacobians and finite differences of its forward kinematics, numpy's pinv."""

import math

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dezniro.kinematics.twist import (
    axis_angle,
    dpinv,
    dpinv_apply,
    nullspace,
    padded,
    quat_conj,
    quat_mul,
    rotation_vector,
    twist,
)
from dezniro.robots import denir
from dezniro.scenes import table
from dezniro.scenes.objects import ObjectsConfig

RNG = np.random.default_rng(0)


def random_quats(n):
    return Rotation.random(n, random_state=1).as_quat(scalar_first=True)


def test_quaternion_product_matches_scipy_and_mujoco():
    for a, b in zip(random_quats(100), random_quats(100)[::-1]):
        ours = quat_mul(a, b)
        scipy = (Rotation.from_quat(a, scalar_first=True) * Rotation.from_quat(b, scalar_first=True))
        np.testing.assert_allclose(Rotation.from_quat(ours, scalar_first=True).as_matrix(), scipy.as_matrix(),
                                   atol=1e-12)
        mj = np.zeros(4)
        mujoco.mju_mulQuat(mj, a, b)
        np.testing.assert_allclose(ours, mj, atol=1e-15)


def test_conjugate_is_the_inverse():
    for q in random_quats(50):
        np.testing.assert_allclose(quat_mul(q, quat_conj(q)), [1.0, 0.0, 0.0, 0.0], atol=1e-15)
        mj = np.zeros(4)
        mujoco.mju_negQuat(mj, q)
        np.testing.assert_allclose(quat_conj(q), mj, atol=0)


def test_axis_angle_matches_scipy_and_wraps_to_minus_pi_pi():
    for q in random_quats(200):
        r, theta = axis_angle(q)
        assert -math.pi < theta <= math.pi
        np.testing.assert_allclose(r * theta, Rotation.from_quat(q, scalar_first=True).as_rotvec(), atol=1e-9)
        r2, theta2 = axis_angle(-q)  # the same rotation
        np.testing.assert_allclose(r2 * theta2, r * theta, atol=1e-12)
    assert axis_angle(np.array([1.0, 0.0, 0.0, 0.0]))[1] == 0.0


def test_rotation_vector_matches_scipy_and_the_step_by_step_maths():
    """r θ of q_des ⊗ q⁻¹ on floats: scipy's rotation vector of the same relative rotation, and axis_angle of
    quat_mul(q_des, quat_conj(q)), for random pairs, their negatives and equal orientations."""
    qs = random_quats(100)
    for a, b in zip(qs, qs[::-1]):
        for q, q_des in ((a, b), (-a, b), (a, -b), (a, a)):
            ours = np.array(rotation_vector(q, q_des))
            rel = Rotation.from_quat(q_des, scalar_first=True) * Rotation.from_quat(q, scalar_first=True).inv()
            np.testing.assert_allclose(ours, rel.as_rotvec(), atol=1e-9)
            r, theta = axis_angle(quat_mul(q_des, quat_conj(q)))
            np.testing.assert_allclose(ours, r * theta, atol=1e-12)


def test_twist_against_mju_subquat():
    """MuJoCo's mju_subQuat(qa, qb) is the rotation vector from qb to qa in qb's own frame; the lab's ω is in
    the world frame: ω Δt = R(qb) · subQuat."""
    dt = 0.01
    for qa, qb in zip(random_quats(100), random_quats(100)[::-1]):
        p, p_des = RNG.normal(size=3), RNG.normal(size=3)
        t = twist(p, qb, p_des, qa, dt)
        np.testing.assert_allclose(t[:3], (p_des - p) / dt, atol=1e-12)
        sub = np.zeros(3)
        mujoco.mju_subQuat(sub, qa, qb)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, qb)
        np.testing.assert_allclose(t[3:] * dt, rot.reshape(3, 3) @ sub, atol=1e-9)
        r, theta = axis_angle(quat_mul(qa, quat_conj(qb)))  # the lab's steps one by one
        np.testing.assert_allclose(t[3:] * dt, r * theta, atol=1e-12)
    q = random_quats(1)[0]
    assert not twist(p, q, p, q, dt).any(), "no error, no twist"
    np.testing.assert_allclose(twist(p, q, p, -q, dt), 0.0, atol=1e-6)  # −q is the same orientation


def test_damped_pseudoinverse_tends_to_numpy_pinv():
    for _ in range(20):
        j = RNG.normal(size=(6, 7))
        np.testing.assert_allclose(dpinv(j, 1e-12), np.linalg.pinv(j), atol=1e-8)
        assert np.abs(dpinv(j, 1e-2) - np.linalg.pinv(j)).max() > 1e-6, "the damping must act"


def test_projector_equals_its_one_solve_form():
    """The controller computes q̇₁ + N q̇₂ as q̇₂ + J⁺ (T − J q̇₂) with one solve (``dpinv_apply``): the same
    vector as the lab's J⁺ T + (I − J⁺ J) q̇₂ with the matrices formed, and J⁺ v itself as ``dpinv(j) @ v``."""
    for _ in range(20):
        j, qd2, t = RNG.normal(size=(6, 7)), RNG.normal(size=7), RNG.normal(size=6)
        for eps in (1e-10, 1e-6, 1e-2):
            jp = dpinv(j, eps)
            np.testing.assert_allclose(dpinv_apply(j, eps, t), jp @ t, rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(qd2 + dpinv_apply(j, eps, t - j @ qd2), jp @ t + nullspace(j, jp) @ qd2,
                                       rtol=1e-9, atol=1e-10)
        je = RNG.normal(size=(3, 7))  # the elbow's linear rows
        np.testing.assert_allclose(dpinv_apply(je, 1e-6, t[:3]), dpinv(je, 1e-6) @ t[:3], rtol=1e-10, atol=1e-12)


def test_nullspace_residual_is_the_damping_alone():
    """J N = ε (J Jᵀ + ε I)⁻¹ J: bounded by ε / σ_min, and linear in ε (so it vanishes as ε → 0)."""
    for _ in range(20):
        j = RNG.normal(size=(6, 7))
        sigma_min = np.linalg.svd(j, compute_uv=False)[-1]
        residual = {}
        for eps in (1e-10, 1e-6):
            residual[eps] = np.linalg.norm(j @ nullspace(j, dpinv(j, eps)), 2)
            assert residual[eps] <= eps / sigma_min * 1.001 + 1e-12
        assert 0.9e4 < residual[1e-6] / residual[1e-10] < 1.1e4


@pytest.fixture(scope="session")  # built once a worker: xdist interleaves modules
def arm_world():
    model = table.build(denir.DenirConfig(arms="velocity"), ObjectsConfig()).spec.compile()
    return model


def arm_jacobian(model, data, site=None, body=None):
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    if site is not None:
        mujoco.mj_jacSite(model, data, jp, jr, model.site(site).id)
    else:
        mujoco.mj_jacBody(model, data, jp, jr, model.body(body).id)
    dofs = denir.joint_dof_indices(model, "left")
    return np.vstack([jp, jr])[:, dofs]


def test_tcp_jacobian_matches_finite_differences_of_forward_kinematics(arm_world):
    model = arm_world
    data = mujoco.MjData(model)
    qadr = denir.joint_qpos_indices(model, "left")
    lo, hi = model.jnt_range[[model.joint(f"left/{j}").id for j in denir.ARM_JOINTS]].T
    h = 1e-6
    for q in RNG.uniform(lo * 0.8, hi * 0.8, (10, 7)):
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        j = arm_jacobian(model, data, site="left/tcp")
        p0 = data.site("left/tcp").xpos.copy()
        m0 = data.site("left/tcp").xmat.reshape(3, 3).copy()
        for k in range(7):
            data.qpos[qadr] = q
            data.qpos[qadr[k]] += h
            mujoco.mj_kinematics(model, data)
            dp = (data.site("left/tcp").xpos - p0) / h
            dr = Rotation.from_matrix(data.site("left/tcp").xmat.reshape(3, 3) @ m0.T).as_rotvec() / h
            np.testing.assert_allclose(j[:3, k], dp, atol=1e-5)
            np.testing.assert_allclose(j[3:, k], dr, atol=1e-5)


def test_nullspace_motion_leaves_the_hand_still(arm_world):
    """On the arm's own Jacobian with the lab's ε = 1e-10: ‖J N q̇₂‖ ≤ ε / σ_min for random unit q̇₂, so below
    1e-9 wherever the smallest singular value is 0.1 or more (away from singularities; near one, at σ_min =
    0.003, the damping lets 1e-8 through)."""
    model = arm_world
    data = mujoco.MjData(model)
    qadr = denir.joint_qpos_indices(model, "left")
    lo, hi = model.jnt_range[[model.joint(f"left/{j}").id for j in denir.ARM_JOINTS]].T
    for q in RNG.uniform(lo * 0.8, hi * 0.8, (50, 7)):
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        j = arm_jacobian(model, data, site="left/tcp")
        n = nullspace(j, dpinv(j, 1e-10))
        qd2 = RNG.normal(size=7)
        residual = np.linalg.norm(j @ n @ (qd2 / np.linalg.norm(qd2)))
        sigma_min = np.linalg.svd(j, compute_uv=False)[-1]
        assert residual <= 1e-10 / sigma_min * 1.01 + 1e-14
        if sigma_min >= 0.1:
            assert residual < 1e-9


def test_padded_elbow_jacobian_equals_mujocos_over_the_arm(arm_world):
    """The lab's elbow Jacobian over the first four joints, padded to 6x7, is MuJoCo's mj_jacBody at the elbow
    over all seven (the wrist joints do not move the elbow)."""
    model = arm_world
    data = mujoco.MjData(model)
    qadr = denir.joint_qpos_indices(model, "left")
    data.qpos[qadr] = [0.3, -0.5, 0.2, 1.0, 0.4, 0.6, -0.2]
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    full = arm_jacobian(model, data, body="left/e1")
    np.testing.assert_allclose(padded(full[:, :4], 7), full, atol=1e-15)
    assert np.abs(full[:, 4:]).max() == 0.0


def test_slerp_matches_scipy():
    from scipy.spatial.transform import Slerp

    from dezniro.control.cartesian import slerp

    qs = random_quats(40)
    for q0, q1 in zip(qs[:20], qs[20:]):
        ref = Slerp([0.0, 1.0], Rotation.from_quat(np.stack([q0, q1]), scalar_first=True))
        for s in (0.0, 0.1, 0.5, 0.9, 1.0):
            ours = Rotation.from_quat(slerp(q0, q1, s), scalar_first=True)
            assert (ours.inv() * ref([s])[0]).magnitude() < 1e-9
    q = qs[0]
    np.testing.assert_allclose(slerp(q, q, 0.3), q, atol=1e-15)
    np.testing.assert_allclose(slerp(q, -q, 0.7), q, atol=1e-12), "the same rotation: no turn"
