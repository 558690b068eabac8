"""The top-down floating gripper both rope backends share: limits, kinematics, move_to, execute_path.

Configuration ``q = (x, y, z, yaw)`` of the fingers' point (the grasp frame). A backend supplies
``_travel(goal)``, the straight-line move that steps its physics, and the fingers.
"""

from __future__ import annotations

import abc
import math
from typing import Literal

import numpy as np

from ..interfaces.robot import Robot
from ..types import FloatArray, Pose, PrimitiveResult
from .rope_on_table import RopeOnTableConfig

__all__ = ["FloatingGripper", "gripper_limits", "wrap_yaw"]

_LIMIT_TOL = 1e-9
_TILT_TOL = 1e-6


def wrap_yaw(angle: float) -> float:
    """``angle`` wrapped into [-pi, pi)."""
    return float((angle + math.pi) % (2.0 * math.pi) - math.pi)


def gripper_limits(config: RopeOnTableConfig, home: FloatArray) -> FloatArray:
    """``(4, 2)`` bounds of ``q``: the table (and the home point) in x, y; table top to below the camera in z."""
    x0, x1 = config.camera.look_at[0] - config.table.size_x / 2, config.camera.look_at[0] + config.table.size_x / 2
    y0, y1 = config.camera.look_at[1] - config.table.size_y / 2, config.camera.look_at[1] + config.table.size_y / 2
    z0 = config.table.height
    z1 = max(config.table.height + 0.9 * config.camera.distance, float(home[2]))
    limits = np.array([
        [min(x0, home[0]), max(x1, home[0])],
        [min(y0, home[1]), max(y1, home[1])],
        [z0, z1],
        [-math.pi, math.pi],
    ])
    limits.setflags(write=False)
    return limits


class FloatingGripper(Robot):
    """A top-down gripper whose configuration is the grasp frame itself (identity kinematics)."""

    kind: Literal["floating_gripper", "arm"] = "floating_gripper"
    _limits: FloatArray

    @abc.abstractmethod
    def _travel(self, goal: FloatArray) -> PrimitiveResult:
        """Move in a straight line (and the shortest turn) to configuration ``goal``, stepping physics."""

    def forward_kinematics(self, q: FloatArray) -> Pose:
        """The identity: ``q`` is already the grasp-frame position and yaw."""
        values = np.asarray(q, dtype=float).reshape(-1)
        if values.shape != (4,):
            raise ValueError(f"q: expected (x, y, z, yaw), got shape {values.shape}")
        return Pose.from_xyz_yaw(float(values[0]), float(values[1]), float(values[2]), yaw=float(values[3]))

    def inverse_kinematics(self, pose: Pose, *, seed: FloatArray | None = None) -> FloatArray | None:
        """``(x, y, z, yaw)`` of a top-down ``pose`` inside the limits (yaw wrapped), else None."""
        position = np.asarray(pose.position, dtype=float)
        quat = np.asarray(pose.quaternion, dtype=float)
        if position.shape != (3,) or quat.shape != (4,) or not (np.all(np.isfinite(position))
                                                                and np.all(np.isfinite(quat))):
            return None
        norm = float(np.linalg.norm(quat))
        if norm <= 0.0:
            return None
        _, x, y, _ = quat / norm
        # The gripper only turns about z: the rotated z axis must stay vertical.
        z_axis_z = 1.0 - 2.0 * (x * x + y * y)
        if z_axis_z < 1.0 - _TILT_TOL:
            return None
        q = np.array([*position, wrap_yaw(pose.yaw)])
        return q if self._within(q) else None

    def _within(self, q: FloatArray) -> bool:
        lo, hi = self._limits[:, 0], self._limits[:, 1]
        return bool(np.all(np.isfinite(q)) and np.all(q >= lo - _LIMIT_TOL) and np.all(q <= hi + _LIMIT_TOL))

    def is_state_valid(self, q: FloatArray) -> bool:
        """Inside the limits (so never below the table top); the gripper collides with nothing."""
        values = np.asarray(q, dtype=float).reshape(-1)
        return values.shape == (4,) and self._within(values)

    # ------------------------------------------------------------------ motion
    def move_to(self, pose: Pose, *, linear: bool = False) -> PrimitiveResult:
        """Move the fingers to ``pose`` at ``gripper.speed``; a floating gripper always moves in a straight line.

        Returns:
            The executed ``(K, 4)`` configurations and simulated time; ``failure="unreachable"``
            outside the limits, ``"simulator_fault"`` (with the reason) when physics breaks.
        """
        goal = self.inverse_kinematics(pose)
        if goal is None:
            return PrimitiveResult(success=False, failure="unreachable",
                                   message=f"pose {np.round(np.asarray(pose.position), 4).tolist()} yaw "
                                           f"{pose.yaw:.3f} is outside the gripper's limits or not top-down")
        return self._travel(goal)

    def execute_path(self, path: FloatArray) -> PrimitiveResult:
        """Follow a ``(K, 4)`` path of configurations, waypoint by waypoint."""
        waypoints = np.asarray(path, dtype=float)
        if waypoints.ndim != 2 or waypoints.shape[1] != 4 or len(waypoints) == 0:
            return PrimitiveResult(success=False, failure="invalid_path",
                                   message=f"expected a (K, 4) path, got shape {waypoints.shape}")
        invalid = [i for i, q in enumerate(waypoints) if not self.is_state_valid(q)]
        if invalid:
            first = invalid[0]
            return PrimitiveResult(success=False, failure="invalid_path",
                                   message=f"waypoint {first} {waypoints[first].tolist()} is outside the limits")
        parts: list[FloatArray] = []
        sim_time = 0.0
        for q in waypoints:
            result = self._travel(q)
            sim_time += result.sim_time
            if result.trajectory is not None:
                parts.append(result.trajectory)
            if not result.success:
                return PrimitiveResult(success=False, failure=result.failure, message=result.message,
                                       trajectory=np.concatenate(parts) if parts else None, sim_time=sim_time)
        return PrimitiveResult(success=True, trajectory=np.concatenate(parts), sim_time=sim_time)

