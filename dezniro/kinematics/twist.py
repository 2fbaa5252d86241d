"""The velocity-control lab's maths (tasks D–G): quaternions, the twist between two poses, the damped
pseudoinverse, the null-space projector, and a link's Jacobian padded to the arm's seven columns.

Quaternions are (w, x, y, z), unit, Hamilton product, as MuJoCo's. Angular velocities are in the world frame
(the rows of MuJoCo's ``mj_jacSite``).
"""

from __future__ import annotations

import glob
import importlib.machinery
import importlib.util
import math
import os
import sys
from typing import Any

import numpy as np
from numpy.typing import NDArray

Vec = NDArray[np.float64]


def quat_mul(a: Vec, b: Vec) -> Vec:
    """The Hamilton product a ⊗ b of two quaternions (w, x, y, z)."""
    aw, ax, ay, az = (float(c) for c in a)
    bw, bx, by, bz = (float(c) for c in b)
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def quat_conj(q: Vec) -> Vec:
    """The conjugate (w, −x, −y, −z): the inverse of a unit quaternion."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def axis_angle(q: Vec) -> tuple[Vec, float]:
    """A unit quaternion as a rotation axis r (unit) and an angle θ [rad] wrapped to (−π, π].

    The angle of q and of −q (the same rotation) wrap to the same rotation vector r θ.
    """
    w, x, y, z = (float(c) for c in q)
    s = math.sqrt(x * x + y * y + z * z)  # floats, not numpy: this runs every control tick on 3 numbers
    if s < 1e-15:
        return np.array([1.0, 0.0, 0.0]), 0.0
    theta = 2.0 * math.atan2(s, w)  # in [0, 2π]
    if theta > math.pi:
        theta -= 2.0 * math.pi
    return np.array([x / s, y / s, z / s]), theta


def rotation_vector(q: Vec, q_des: Vec) -> tuple[float, float, float]:
    """r θ [rad] of the rotation Δq = q_des ⊗ q⁻¹ from q to q_des, θ wrapped to (−π, π]: ``axis_angle`` of
    ``quat_mul(q_des, quat_conj(q))`` written out on floats (it runs every control tick, and numpy's cost is
    per call, not per number)."""
    aw, ax, ay, az = q_des.tolist()
    bw, bx, by, bz = q.tolist()  # q⁻¹ = (bw, −bx, −by, −bz)
    w = aw * bw + ax * bx + ay * by + az * bz
    x = -aw * bx + ax * bw - ay * bz + az * by
    y = -aw * by + ax * bz + ay * bw - az * bx
    z = -aw * bz - ax * by + ay * bx + az * bw
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-15:
        return 0.0, 0.0, 0.0
    theta = 2.0 * math.atan2(s, w)
    if theta > math.pi:
        theta -= 2.0 * math.pi
    k = theta / s
    return x * k, y * k, z * k


def twist(p: Vec, q: Vec, p_des: Vec, q_des: Vec, dt_s: float) -> Vec:
    """The lab's task D: the twist [dP, ω] [m/s, rad/s] that reaches (p_des, q_des) from (p, q) in dt_s.

    dP = (P_des − P)/Δt; Δq = q_des ⊗ q⁻¹ as axis r and angle θ; ω = r θ / Δt (``rotation_vector``).
    """
    rx, ry, rz = rotation_vector(q, q_des)
    (px, py, pz), (dx, dy, dz) = p.tolist(), p_des.tolist()
    return np.array([(dx - px) / dt_s, (dy - py) / dt_s, (dz - pz) / dt_s, rx / dt_s, ry / dt_s, rz / dt_s])


_LAPACK: list[Any] = []  # LAPACK's dposv, once the first solve has loaded it


def _dposv() -> Any:
    """LAPACK's ``dposv``: SciPy's own wrapper (``scipy.linalg.lapack.dposv``, the very same function object),
    loaded by the first solve from SciPy's compiled ``_flapack`` module alone.

    Importing ``scipy.linalg.lapack`` costs 0.2 s, nearly all of it SciPy's array-API layer, which a 6x6 solve
    does not use; the extension module itself loads in 10 ms. It is registered under its own name, so a later
    ``import scipy.linalg`` reuses it. Where SciPy's layout differs (another build), the plain import does it.
    """
    if not _LAPACK:
        _LAPACK.append(_flapack().dposv)
    return _LAPACK[0]


def _flapack() -> Any:
    """SciPy's ``scipy.linalg._flapack`` extension module, loaded without importing the ``scipy`` package."""
    name = "scipy.linalg._flapack"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec("scipy")
    folders = list(spec.submodule_search_locations or []) if spec is not None else []
    files = [
        f for d in folders if os.path.isdir(os.path.join(d, "linalg"))
        for f in glob.glob(os.path.join(d, "linalg", "_flapack.*"))
        if f.endswith(tuple(importlib.machinery.EXTENSION_SUFFIXES))
    ]
    if len(files) == 1:
        found = importlib.util.spec_from_file_location(name, files[0])
        if found is not None and found.loader is not None:
            module = importlib.util.module_from_spec(found)
            sys.modules[name] = module
            try:
                found.loader.exec_module(module)
                return module
            except ImportError:
                del sys.modules[name]
    from scipy.linalg import _flapack  # the general way: SciPy's whole start

    return _flapack


def dpinv(j: Vec, eps: float) -> Vec:
    """The lab's damped pseudoinverse J⁺ = Jᵀ (J Jᵀ + ε I)⁻¹ (task E), ε > 0.

    Computed as (A⁻¹ J)ᵀ with A = J Jᵀ + ε I, the same matrix since A is symmetric: one solve, no inverse.
    A is symmetric positive definite for ε > 0, so LAPACK's Cholesky solver ``dposv`` does it (called directly:
    2.5x cheaper than ``np.linalg.solve`` on a 6x6, where the generic checks cost more than the arithmetic).
    """
    j = np.asarray(j, dtype=float)
    a = j @ j.T
    a.flat[:: a.shape[0] + 1] += eps
    _, x, info = _dposv()(a, j)
    if info != 0:  # not positive definite: only for a degenerate J with a vanishing ε
        x = np.linalg.solve(a, j)
    return np.asarray(x.T, dtype=np.float64)


def dpinv_apply(j: Vec, eps: float, v: Vec) -> Vec:
    """J⁺ v with the lab's damped pseudoinverse, without forming J⁺: Jᵀ x with (J Jᵀ + ε I) x = v, one
    Cholesky solve of one vector. The controller uses it for q̇₁ + N q̇₂ = q̇₂ + J⁺ (T − J q̇₂), the same vector
    as J⁺ T + (I − J⁺ J) q̇₂ (``dpinv`` and ``nullspace``) in one solve instead of a matrix and two products.
    """
    a = j @ j.T
    a.flat[:: a.shape[0] + 1] += eps
    _, x, info = _dposv()(a, v)
    if info != 0:
        x = np.linalg.solve(a, v)
    return np.asarray(j.T @ x, dtype=np.float64)


def nullspace(j: Vec, j_pinv: Vec) -> Vec:
    """The null-space projector N = I − J⁺ J (task F): q̇₁ + N q̇₂ leaves J q̇₁ unchanged."""
    return np.eye(j.shape[1]) - j_pinv @ j


def padded(j_link: Vec, columns: int) -> Vec:
    """A link's Jacobian over its first joints (6 x k) padded with zero columns to 6 x ``columns`` (task G ii:
    the elbow's 6x4 to the arm's 6x7)."""
    out = np.zeros((j_link.shape[0], columns))
    out[:, : j_link.shape[1]] = j_link
    return out
