"""The lab's Python interface for a step sequence: ``servo_to_pose``, ``gripper_open``, ``gripper_close``.

    script = Script()
    left = script.arm("left")
    left.servo_to_pose([0.75, 0.5, 1.15], rpy=[0, math.pi, 0])
    left.gripper_close()
    steps = script.steps   # the same StepConfig tuple a scenario file's [[steps]] parse into

Nothing moves here: the steps run through the one step loop like a scenario file's (``ManipulateTask``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

from dezniro.control.sequence import StepConfig

Side = Literal["left", "right"]


@dataclass
class Script:
    """An ordered list of steps for both arms."""

    _steps: list[StepConfig] = field(default_factory=list)

    def arm(self, side: Side) -> ArmScript:
        """Commands for one arm, ``"left"`` or ``"right"``."""
        if side not in ("left", "right"):
            raise ValueError(f"unknown arm '{side}'; valid: left, right")
        return ArmScript(self, side)

    @property
    def steps(self) -> tuple[StepConfig, ...]:
        """The steps so far."""
        return tuple(self._steps)


@dataclass
class ArmScript:
    """One arm's commands, appended to the script in call order."""

    script: Script
    side: Side

    def servo_to_pose(
        self, xyz: Sequence[float], rpy: Sequence[float], move_s: float = 2.0, with_previous: bool = False,
        label: str = "",
    ) -> None:
        """Move the TCP to ``xyz`` [m] with orientation ``rpy`` = (roll, pitch, yaw) [rad]."""
        x, y, z = (float(v) for v in xyz)
        roll, pitch, yaw = (float(v) for v in rpy)
        self.script._steps.append(StepConfig(arm=self.side, xyz_m=(x, y, z), rpy=(roll, pitch, yaw),
                                             move_s=move_s, with_previous=with_previous, label=label))

    def gripper_open(self, wait_s: float = 0.8) -> None:
        """Open the gripper and wait for it."""
        self.script._steps.append(StepConfig(arm=self.side, gripper="open", wait_s=wait_s))

    def gripper_close(self, wait_s: float = 1.0) -> None:
        """Close the gripper (force-limited) and wait for it."""
        self.script._steps.append(StepConfig(arm=self.side, gripper="close", wait_s=wait_s))
