"""Lab 1 (model), the joint PID of the 3-link arm: fill in ``pid_torque``.

Run it (from this folder)::

    run-scenario arm-pid.toml          # the three targets with the file's gains (Kp 500, Kd 750)
    run-scenario arm-gain-sweep.toml   # the lab's tuning table, every row through your PID

``StudentPid`` is plugged into the ``arm`` group by the files' ``[controllers]``: the task hands it the joint
reference through the IK targets (``task.reference(t)``: q, q̇, q̈ of the minimum-jerk moves) and the file's
gains (``task.settings``: kp, ki, kd per joint), and it returns the three motor torques every tick. The
reference solution is dezniro's own ``dezniro.control.pid.pid_torque``.
"""

import numpy as np


def pid_torque(kp, ki, kd, error, integral, error_rate):
    """The joint torques [N·m] of the PID law, one per joint (numpy arrays of three).

    The lab: "the controller output is the sum of three terms: proportional to the error, to its integral
    over time, and to its rate of change". ``error`` = q_ref − q [rad], ``integral`` = ∫ error dt [rad·s],
    ``error_rate`` = q̇_ref − q̇ [rad/s]; the gains are kp [N·m/rad], ki [N·m/(rad·s)], kd [N·m·s/rad].
    """
    raise NotImplementedError("fill in pid_torque in examples/model/pid.py (the lab's PID law, one torque per joint)")


class StudentPid:
    """The arm's PID: your ``pid_torque`` on the error to the task's reference, clipped to the motors."""

    def reset(self, model, data, task):
        self.task = task
        gains = task.settings  # the file's [controller]: kp, ki, kd per joint (a gain table's row in a sweep)
        self.kp, self.ki, self.kd = np.array(gains.kp), np.array(gains.ki), np.array(gains.kd)
        self.qadr = [model.jnt_qposadr[model.joint(j).id] for j in task.joints]
        self.dadr = [model.jnt_dofadr[model.joint(j).id] for j in task.joints]
        self.lo = np.array([a.ctrlrange[0] for a in task.actuators])
        self.hi = np.array([a.ctrlrange[1] for a in task.actuators])
        self.limit = np.array(gains.integral_limit_rad_s)
        self.integral = np.zeros(len(task.joints))

    def __call__(self, data):
        q_ref, qd_ref, _ = self.task.reference(data.time)
        error = q_ref - data.qpos[self.qadr]
        self.integral = np.clip(self.integral + error * self.task.dt, -self.limit, self.limit)
        tau = pid_torque(self.kp, self.ki, self.kd, error, self.integral, qd_ref - data.qvel[self.dadr])
        return np.clip(tau, self.lo, self.hi)
