"""A floating point gripper over named points: the robot the primitive contract checks drive.

It moves exactly where it is told (or refuses a move through a forbidden box, to check how
failures propagate), catches the nearest point within ``reach`` of its fingers, and carries what it
holds with it; the checks read where things end up. Primitives are checked on it through the
:class:`~manipipe.core.interfaces.robot.Robot` interface only; the engine arms run the same
primitives in their own tests.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Literal

import numpy as np

from ..interfaces.robot import Robot
from ..types import FloatArray, GripperResult, Pose, PrimitiveResult

__all__ = ["PointGripper"]


class PointGripper(Robot):
    """Configuration ``(x, y, z)`` of the fingers; ``points`` maps names to positions it may catch.

    Args:
        points: graspable things by name.
        reach: a point within this distance (m) of the fingers is caught.
        forbidden_z_below: moves to a height below this fail with ``blocked`` (None: none fail).
        kind: ``floating_gripper`` or ``arm`` (an arm makes primitives ask for a planner).
    """

    kind: Literal["floating_gripper", "arm"] = "floating_gripper"

    def __init__(self, points: Mapping[str, FloatArray] | None = None, *, reach: float = 0.015,
                 forbidden_z_below: float | None = None,
                 kind: Literal["floating_gripper", "arm"] = "floating_gripper") -> None:
        self.points = {name: np.asarray(p, dtype=float) for name, p in (points or {}).items()}
        self.reach = reach
        self.forbidden_z_below = forbidden_z_below
        self.kind = kind
        self.q = np.array([0.0, 0.0, 0.3])
        self.attached: str | None = None

    @property
    def joint_limits(self) -> FloatArray:
        """A 2 m cube around the origin."""
        return np.array([[-1.0, 1.0], [-1.0, 1.0], [-1.0, 1.0]])

    def joint_positions(self) -> FloatArray:
        """Where the fingers are."""
        return self.q.copy()

    def end_effector_pose(self) -> Pose:
        """The fingers' point, top-down."""
        return Pose(position=self.q.copy())

    def forward_kinematics(self, q: FloatArray) -> Pose:
        """The identity."""
        return Pose(position=np.asarray(q, dtype=float))

    def inverse_kinematics(self, pose: Pose, *, seed: FloatArray | None = None) -> FloatArray | None:
        """The pose's position."""
        return np.asarray(pose.position, dtype=float)

    def is_state_valid(self, q: FloatArray) -> bool:
        """Above ``forbidden_z_below`` (when set)."""
        return self.forbidden_z_below is None or float(np.asarray(q)[2]) >= self.forbidden_z_below

    def move_to(self, pose: Pose, *, linear: bool = False) -> PrimitiveResult:
        """Jump to the pose's position, carrying what is held; a forbidden height fails as ``blocked``."""
        goal = np.asarray(pose.position, dtype=float)
        if not self.is_state_valid(goal):
            return PrimitiveResult(success=False, failure="blocked", message=f"z {goal[2]:.3f} is forbidden")
        return self.execute_path(goal[None])

    def execute_path(self, path: FloatArray) -> PrimitiveResult:
        """Jump to the path's last configuration, carrying what is held."""
        goal = np.asarray(path, dtype=float)[-1]
        if self.attached is not None:
            self.points[self.attached] = self.points[self.attached] + (goal - self.q)
        self.q = goal.copy()
        return PrimitiveResult(success=True, trajectory=np.asarray(path, dtype=float), sim_time=0.1)

    def close_gripper(self) -> GripperResult:
        """Catch the nearest point within ``reach``."""
        if self.attached is not None:
            return GripperResult(attached=self.attached)
        if self.points:
            name, point = min(self.points.items(), key=lambda item: float(np.linalg.norm(item[1] - self.q)))
            if float(np.linalg.norm(point - self.q)) <= self.reach:
                self.attached = name
                return GripperResult(attached=name)
        return GripperResult(attached=None, message="void grasp: nothing within reach")

    def open_gripper(self) -> None:
        """Let go (what was held stays where it is)."""
        self.attached = None

    def go_home(self) -> PrimitiveResult:
        """Back to 0.3 m above the origin."""
        return self.execute_path(np.array([[0.0, 0.0, 0.3]]))
