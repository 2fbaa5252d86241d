"""The interaction lab's Task A (Euler angles) and our arm model against Baxter's DH table."""

import math

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dezniro.kinematics.dh import dh_matrix_standard
from dezniro.kinematics.euler import rotation_from_rpy, rpy_from_rotation
from dezniro.paths import ASSETS_DIR

# Rethink's Baxter kinematics, standard DH per arm from the S0 joint frame: (theta offset, d, a, alpha).
BAXTER_DH = [
    (0.0, 0.27035, 0.069, -math.pi / 2),
    (math.pi / 2, 0.0, 0.0, math.pi / 2),
    (0.0, 0.36442, 0.069, -math.pi / 2),
    (0.0, 0.0, 0.0, math.pi / 2),
    (0.0, 0.37429, 0.010, -math.pi / 2),
    (0.0, 0.0, 0.0, math.pi / 2),
    (0.0, 0.229525, 0.0, 0.0),
]


def test_lab_matrices():
    np.testing.assert_allclose(rotation_from_rpy(0.0, math.pi, 0.0), np.diag([-1.0, 1.0, -1.0]), atol=1e-12)
    left = rotation_from_rpy(roll=-math.pi / 2, pitch=0.0, yaw=math.pi)
    np.testing.assert_allclose(left, [[-1, 0, 0], [0, 0, -1], [0, -1, 0]], atol=1e-12)
    right = rotation_from_rpy(roll=math.pi / 2, pitch=0.0, yaw=math.pi)
    np.testing.assert_allclose(right, [[-1, 0, 0], [0, 0, 1], [0, 1, 0]], atol=1e-12)


def test_rpy_matches_scipy_and_round_trips():
    rng = np.random.default_rng(0)
    for roll, pitch, yaw in rng.uniform([-math.pi, -1.5, -math.pi], [math.pi, 1.5, math.pi], (200, 3)):
        r = rotation_from_rpy(roll, pitch, yaw)
        np.testing.assert_allclose(r, Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix(), atol=1e-12)
        np.testing.assert_allclose(rpy_from_rotation(r), (roll, pitch, yaw), atol=1e-9)


def test_rpy_at_gimbal_lock_still_reproduces_the_rotation():
    r = rotation_from_rpy(0.3, math.pi / 2, -0.8)
    np.testing.assert_allclose(rotation_from_rpy(*rpy_from_rotation(r)), r, atol=1e-9)


def test_arm_model_matches_baxter_dh():
    model = mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "denir" / "arm.xml"))
    data = mujoco.MjData(model)
    flange = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "flange")
    lo, hi = model.jnt_range[:7].T
    rng = np.random.default_rng(1)
    for q in rng.uniform(lo, hi, (200, 7)):
        data.qpos[:7] = q
        mujoco.mj_kinematics(model, data)
        t = np.eye(4)
        for qi, (offset, d, a, alpha) in zip(q, BAXTER_DH):
            t = t @ dh_matrix_standard(qi + offset, d, a, alpha)
        np.testing.assert_allclose(data.site_xpos[flange], t[:3, 3], atol=1e-9)
        np.testing.assert_allclose(data.site_xmat[flange].reshape(3, 3), t[:3, :3], atol=1e-9)


def test_joint_limits_and_torques_are_baxters():
    from dezniro.robots.actuators import add_arm_actuators

    spec = mujoco.MjSpec.from_file(str(ASSETS_DIR / "denir" / "arm.xml"))
    add_arm_actuators(spec, "position")
    model = spec.compile()
    expected = {"s0": (-1.7016, 1.7016), "s1": (-2.147, 1.047), "e0": (-3.0542, 3.0542), "e1": (-0.05, 2.618),
                "w0": (-3.059, 3.059), "w1": (-1.5707, 2.094), "w2": (-3.059, 3.059)}
    for name, (lo, hi) in expected.items():
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        assert tuple(model.jnt_range[j]) == pytest.approx((lo, hi))
        assert tuple(model.actuator_ctrlrange[a]) == pytest.approx((lo, hi))
        peak = 50.0 if name in ("s0", "s1", "e0", "e1") else 15.0
        assert tuple(model.actuator_forcerange[a]) == pytest.approx((-peak, peak))


def test_quaternions_of_matrices_are_scipys_to_the_bit():
    """The logger's quaternions (w, x, y, z) of rotation matrices equal SciPy's canonical ones bit for bit, on
    random rotations and on the cases that pick each of Shepperd's four formulas and the sign rule."""
    from scipy.spatial.transform import Rotation

    from dezniro.kinematics.quaternions import from_matrices

    turns = [Rotation.from_rotvec(v).as_matrix() for v in (
        [np.pi, 0, 0], [0, np.pi, 0], [0, 0, np.pi], [0, 0, 0], [np.pi / 2, 0, 0], [0, -np.pi, 0])]
    matrices = np.concatenate([Rotation.random(20000, random_state=3).as_matrix(), np.array(turns)])
    ours = from_matrices(matrices.reshape(-1, 9))
    theirs = np.roll(Rotation.from_matrix(matrices).as_quat(canonical=True), 1, axis=1)
    assert ours.tobytes() == theirs.tobytes()
    # the sign as the formula gives it (what the velocity task's references use, SciPy's as_quat())
    raw = from_matrices(matrices.reshape(-1, 9), canonical=False)
    assert raw.tobytes() == np.roll(Rotation.from_matrix(matrices).as_quat(), 1, axis=1).tobytes()
