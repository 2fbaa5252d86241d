"""Lab 3 (interact), velocity control of one arm (tasks D-G): fill in ``twist``, ``damped_pinv``,
``null_space`` and ``posture_velocity``.

Run it (from this folder)::

    run-scenario velocity-circle.toml    # the hand draws a circle (tasks D, E: the twist, J⁺)
    run-scenario velocity-pick.toml      # the hand picks a brick up
    run-scenario velocity-posture.toml   # the hand holds still while the null space moves the arm (task G i)

``StudentTwist`` is plugged into the ``left_arm`` group by the files' ``[controllers]``: the task hands it the
hand's reference pose in time (``task.reference(t)``: position [m], quaternion w x y z), the file's
``[controller]`` (``task.settings``: ``epsilon``, ``twist_dt_s``, ``posture_gain``) and, for the posture task,
the target configuration ``task.posture``; it returns the seven joint velocities every tick. The reference
solutions are dezniro's own: ``dezniro.kinematics.twist.twist``, ``.dpinv``, ``.nullspace`` and
``dezniro.control.velocity.posture_velocity``.
"""

import mujoco
import numpy as np


def twist(p, quat, p_des, quat_des, dt):
    """The twist [dP; ω] (6: m/s, then rad/s, world frame) that takes the hand from (p, quat) to
    (p_des, quat_des) in ``dt`` seconds.

    The lab (task D): dP = (P_des − P)/Δt; the orientation error Δq = q_des ⊗ q⁻¹ as an axis r and an angle
    θ, and ω = r θ / Δt. Quaternions are (w, x, y, z), as MuJoCo's.
    """
    raise NotImplementedError("fill in twist in examples/interact/velocity.py (task D: the twist to the next pose)")


def damped_pinv(jacobian, eps):
    """The damped pseudoinverse J⁺ (7x6) of the hand's 6x7 Jacobian.

    The lab (task E): J⁺ = Jᵀ (J Jᵀ + ε I)⁻¹; ε keeps it finite near a singularity.
    """
    raise NotImplementedError("fill in damped_pinv in examples/interact/velocity.py (task E: J⁺ with damping ε)")


def null_space(jacobian, jacobian_pinv):
    """The null-space projector N (7x7): q̇₁ + N q̇₂ moves the hand as q̇₁ alone does.

    The lab (task F): N = I − J⁺ J.
    """
    raise NotImplementedError("fill in null_space in examples/interact/velocity.py (task F: N = I - J+ J)")


def posture_velocity(q, q_des, gain, dt):
    """The secondary task's joint velocity q̇₂ (7) towards the configuration ``q_des``.

    The lab (task G i): q̇₂ = gain (q_des − q) / Δt.
    """
    raise NotImplementedError("fill in posture_velocity in examples/interact/velocity.py (task G i: towards q_des)")


class StudentTwist:
    """q̇ = J⁺ T (+ N q̇₂ with the posture task), scaled down to the servos' speed limits."""

    def reset(self, model, data, task):
        self.model, self.task, self.settings = model, task, task.settings
        side = task.group.split("_")[0]
        self.site = model.site(f"{side}/tcp").id
        self.qadr = [model.jnt_qposadr[model.joint(j).id] for j in task.joints]
        self.dofs = [model.jnt_dofadr[model.joint(j).id] for j in task.joints]
        self.speed = np.array([a.ctrlrange[1] for a in task.actuators])
        self.jp, self.jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))

    def __call__(self, data):
        dt = self.settings.twist_dt_s
        p_des, quat_des = self.task.reference(data.time + dt)  # where the hand should be dt from now
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, data.site_xmat[self.site])
        t = twist(data.site_xpos[self.site].copy(), quat, p_des, quat_des, dt)
        mujoco.mj_jacSite(self.model, data, self.jp, self.jr, self.site)
        j = np.vstack([self.jp, self.jr])[:, self.dofs]
        j_pinv = damped_pinv(j, self.settings.epsilon)
        qd = j_pinv @ t
        if self.task.posture is not None:
            q = data.qpos[self.qadr]
            qd = qd + null_space(j, j_pinv) @ posture_velocity(q, self.task.posture, self.settings.posture_gain, dt)
        return qd / max(1.0, float(np.max(np.abs(qd) / self.speed)))
