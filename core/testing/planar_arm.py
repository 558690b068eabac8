"""A three-link planar arm among circular obstacles: the robot the planner contract checks plan for.

Its kinematics are exact and cheap (closed form), so a check knows the answer: which straight
lines are blocked, which goals are out of reach, which start and goal lie in separate free
regions (the first joint's limits keep the arm from going round an obstacle that its first link
sweeps). Planners are checked on it through the :class:`~manipipe.core.interfaces.robot.Robot`
interface only; the engine-backed arms are checked against the same planners in their own tests.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Literal

import numpy as np

from ..interfaces.robot import Robot
from ..kinematics import KinematicModel, solve_ik
from ..types import FloatArray, GripperResult, Pose, PrimitiveResult

__all__ = ["PlanarArm"]

LINKS = (0.5, 0.4, 0.3)
LIMITS = np.array([[-1.5, 1.5], [-2.5, 2.5], [-2.5, 2.5]])
_SAMPLES = 12


class PlanarArm(Robot):
    """Links of 0.5, 0.4 and 0.3 m in the table plane, joint limits, circle obstacles ``(x, y, radius)``."""

    kind: Literal["floating_gripper", "arm"] = "arm"

    def __init__(self, obstacles: Sequence[tuple[float, float, float]] = (), *,
                 start: Sequence[float] = (0.3, 0.5, -0.5)) -> None:
        self.obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
        self.q = np.asarray(start, dtype=float)
        self.rng = np.random.default_rng(0)

    # ------------------------------------------------------------------ kinematics
    @property
    def joint_limits(self) -> FloatArray:
        """``(3, 2)`` bounds."""
        return LIMITS

    @property
    def kinematics(self) -> KinematicModel:
        """The arm itself: closed-form FK and Jacobian."""
        return self

    def joints(self, q: FloatArray) -> FloatArray:
        """``(4, 2)`` positions of the base, the two elbows and the tip."""
        angles = np.cumsum(np.asarray(q, dtype=float))
        steps = np.column_stack([np.cos(angles), np.sin(angles)]) * np.asarray(LINKS)[:, None]
        return np.vstack([np.zeros(2), np.cumsum(steps, axis=0)])

    def forward(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Tip position (z = 0) and its rotation about z by the summed joint angles."""
        tip = self.joints(q)[-1]
        angle = float(np.sum(q))
        c, s = np.cos(angle), np.sin(angle)
        return np.array([tip[0], tip[1], 0.0]), np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def jacobian(self, q: FloatArray) -> FloatArray:
        """``(6, 3)``: the tip's planar velocity per joint, and a unit rotation rate about z."""
        points = self.joints(q)
        tip = points[-1]
        jac = np.zeros((6, 3))
        for i in range(3):
            arm = tip - points[i]
            jac[0, i], jac[1, i], jac[5, i] = -arm[1], arm[0], 1.0
        return jac

    def joint_positions(self) -> FloatArray:
        """The current configuration."""
        return self.q.copy()

    def forward_kinematics(self, q: FloatArray) -> Pose:
        """The tip pose at ``q`` (yaw = the summed joint angles)."""
        position, _ = self.forward(q)
        return Pose.from_xyz_yaw(float(position[0]), float(position[1]), 0.0, yaw=float(np.sum(q)))

    def end_effector_pose(self) -> Pose:
        """The tip pose now."""
        return self.forward_kinematics(self.q)

    def inverse_kinematics(self, pose: Pose, *, seed: FloatArray | None = None) -> FloatArray | None:
        """A configuration reaching ``pose`` within 0.1 mm, or None."""
        solution = solve_ik(self, pose, seed=self.q if seed is None else seed, rng=self.rng)
        return solution.q if solution.success else None

    # ------------------------------------------------------------------ collision checking
    def is_state_valid(self, q: FloatArray) -> bool:
        """Inside the limits, and no link within an obstacle's radius."""
        values = np.asarray(q, dtype=float)
        if values.shape != (3,) or not np.all(np.isfinite(values)):
            return False
        if np.any(values < LIMITS[:, 0] - 1e-9) or np.any(values > LIMITS[:, 1] + 1e-9):
            return False
        if not len(self.obstacles):
            return True
        points = self.joints(values)
        t = np.linspace(0.0, 1.0, _SAMPLES)[:, None]
        samples = np.vstack([a + t * (b - a) for a, b in itertools.pairwise(points)])
        distances = np.linalg.norm(samples[:, None, :] - self.obstacles[None, :, :2], axis=2)
        return not bool(np.any(distances < self.obstacles[None, :, 2]))

    # ------------------------------------------------------------------ motion
    def execute_path(self, path: FloatArray) -> PrimitiveResult:
        """Jump to the path's last configuration."""
        self.q = np.asarray(path, dtype=float)[-1].copy()
        return PrimitiveResult(success=True, trajectory=np.asarray(path, dtype=float))

    def move_to(self, pose: Pose, *, linear: bool = False) -> PrimitiveResult:
        """Jump to an IK solution of ``pose``."""
        q = self.inverse_kinematics(pose)
        if q is None:
            return PrimitiveResult(success=False, failure="plan_no_ik_solution")
        return self.execute_path(q[None])

    def close_gripper(self) -> GripperResult:
        """A planar arm holds nothing."""
        return GripperResult(attached=None, message="the planar arm has no fingers")

    def open_gripper(self) -> None:
        """Nothing to open."""

    def go_home(self) -> PrimitiveResult:
        """Back to the straight-out configuration."""
        return self.execute_path(np.zeros((1, 3)))
