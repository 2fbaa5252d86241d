"""Lab 3 (interact), torque control (tasks H-I): fill in ``joint_torque``, the lab's τ = Jᵀ F.

Run it (from this folder)::

    run-scenario table-wipe.toml    # the sponge wiped along the table, pressed down with a constant force

``StudentWipe`` is plugged into the ``left_arm`` group by the file's ``[controllers]``: the task hands it the
pick's joint reference (``task.reference(t)``) and the force stage (``task.settings``: its start time, its
phases, each a force, a reference point and a stop, and the Cartesian PD's gains). It plays them as dezniro's
own torque controller does (``dezniro.control.force.TorqueArm``), with your ``joint_torque`` turning the
hand's wrench into the joint torques. The reference solution is ``dezniro.control.force.joint_torque``.
"""

from dezniro.control.force import TorqueArm


def joint_torque(jacobian, wrench):
    """The seven joint torques [N·m] that make the hand exert ``wrench`` = [F; M] (6: N, then N·m, world frame)
    through the hand's 6x7 Jacobian (linear rows, then angular).

    The lab (task H): "the joint torques that produce a force at the end effector are τ = Jᵀ F".
    """
    raise NotImplementedError("fill in joint_torque in examples/interact/torque.py (task H: tau from the wrench)")


class StudentArm(TorqueArm):
    """dezniro's torque controller with the student's τ = Jᵀ F."""

    def joint_torque(self, jacobian, wrench):
        return joint_torque(jacobian, wrench)


class StudentWipe:
    """The wipe: the pick as position control on the motors, then the force phases, then hold."""

    def reset(self, model, data, task):
        self.arm = StudentArm(task.group.split("_")[0], task.reference, task.settings)
        self.arm.reset(model, data)

    def __call__(self, data):
        return self.arm(data)
