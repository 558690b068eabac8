"""The robot a scene holds: a floating gripper or an arm, behind one interface."""

from __future__ import annotations

import abc
import itertools
from typing import TYPE_CHECKING, Literal

import numpy as np

from ..types import FloatArray, GripperResult, Pose, PrimitiveResult

if TYPE_CHECKING:
    from ..kinematics import KinematicModel


class Robot(abc.ABC):
    """What motion primitives and planners drive.

    Joint space is the robot's configuration: an arm's joint angles, or ``(x, y, z, yaw)`` of a
    floating gripper. Planners work in it through :meth:`is_state_valid` (the scene's collision
    checker) and :attr:`joint_limits`; primitives move the end effector with :meth:`move_to` or
    follow a planned path with :meth:`execute_path`.
    """

    kind: Literal["floating_gripper", "arm"]

    @property
    @abc.abstractmethod
    def joint_limits(self) -> FloatArray:
        """``(dof, 2)`` lower and upper bounds of the configuration."""

    @property
    def dof(self) -> int:
        """Number of configuration variables."""
        return int(self.joint_limits.shape[0])

    @abc.abstractmethod
    def joint_positions(self) -> FloatArray:
        """The current configuration."""

    @abc.abstractmethod
    def end_effector_pose(self) -> Pose:
        """The current pose of the grasp frame (between the fingers)."""

    @abc.abstractmethod
    def forward_kinematics(self, q: FloatArray) -> Pose:
        """The grasp-frame pose at configuration ``q``."""

    vertex_prefix: str = "cable"
    """The name of the cable whose vertex indices an ``attached`` integer counts (vertex ``i`` is ``<prefix>_<i>``)."""

    @property
    def holding(self) -> str | None:
        """What the fingers hold (``<cable>_<i>`` or an object's name), or None.

        Reads the ``attached`` attribute robots keep (a vertex index or a name).
        """
        attached = getattr(self, "attached", None)
        return attached if attached is None or isinstance(attached, str) else f"{self.vertex_prefix}_{attached}"

    @property
    def kinematics(self) -> KinematicModel | None:
        """Forward kinematics and the grasp frame's Jacobian (an arm's; None for a floating gripper).

        Planners solve IK and Cartesian lines with it (:mod:`manipipe.core.kinematics`).
        """
        return None

    @abc.abstractmethod
    def inverse_kinematics(self, pose: Pose, *, seed: FloatArray | None = None) -> FloatArray | None:
        """A configuration reaching ``pose`` within the robot's tolerance, or None when none is found."""

    @abc.abstractmethod
    def is_state_valid(self, q: FloatArray) -> bool:
        """Whether configuration ``q`` is inside the limits and collision-free."""

    @abc.abstractmethod
    def move_to(self, pose: Pose, *, linear: bool = False) -> PrimitiveResult:
        """Move the grasp frame to ``pose`` (a straight Cartesian line when ``linear``)."""

    @abc.abstractmethod
    def execute_path(self, path: FloatArray) -> PrimitiveResult:
        """Follow a ``(K, dof)`` joint-space path."""

    @abc.abstractmethod
    def close_gripper(self) -> GripperResult:
        """Close the fingers; attach what lies between them (nothing within reach is a void grasp)."""

    @abc.abstractmethod
    def open_gripper(self) -> None:
        """Open the fingers and let go of whatever is attached."""

    @abc.abstractmethod
    def go_home(self) -> PrimitiveResult:
        """Move to the home pose, out of the camera's view."""

    def is_path_valid(self, path: FloatArray, *, resolution: float) -> bool:
        """Re-check a joint path densely: every ``resolution`` (joint-space distance) along each segment."""
        for a, b in itertools.pairwise(path):
            steps = max(1, int(np.ceil(float(np.linalg.norm(b - a)) / resolution)))
            for t in np.linspace(0.0, 1.0, steps + 1):
                if not self.is_state_valid(a + t * (b - a)):
                    return False
        return True
