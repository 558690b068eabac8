"""The top-down floating gripper every backend shares: limits, kinematics, move_to, execute_path.

Configuration ``q = (x, y, z, yaw)`` of the fingers' point (the grasp frame). The straight-line
move that steps physics (``_travel``) lives here too: it drives the scene through
:class:`GripperScene` (one physics step, the fault, the fastest vertex's speed, moving the clock
on); a backend supplies ``_set`` (put the fingers at a configuration) and the fingers.
"""

from __future__ import annotations

import abc
import math
from typing import Literal, Protocol

import numpy as np

from ..interfaces.robot import Robot
from ..types import FloatArray, Pose, PrimitiveResult
from .description import SceneDescription
from .settling import SteppingSettings, StillnessCriterion, whole_timesteps

__all__ = ["FloatingGripper", "GripperScene", "GripperSpeed", "MotionConfig", "MotionSettings", "gripper_limits",
           "wrap_yaw"]

_LIMIT_TOL = 1e-9
_TILT_TOL = 1e-6


class MotionSettings(SteppingSettings, Protocol):
    """The backend numerics a move reads: the stepping ones and the turning speed."""

    @property
    def yaw_speed(self) -> float:
        """Gripper rotation speed (rad/s)."""
        ...


class GripperSpeed(Protocol):
    """The gripper section of a scene config: how fast the fingers travel."""

    @property
    def speed(self) -> float:
        """Cartesian speed (m/s)."""
        ...


class MotionConfig(Protocol):
    """What a move reads from the backend-neutral scene config: the gripper's speed and the stillness criterion."""

    @property
    def gripper(self) -> GripperSpeed:
        """The gripper section."""
        ...

    @property
    def settle(self) -> StillnessCriterion:
        """When the bodies count as still (the rest of a move is skipped once they are, holding nothing)."""
        ...


class GripperScene(Protocol):
    """What a floating gripper's move reads from and drives in its scene."""

    @property
    def config(self) -> MotionConfig:
        """The backend-neutral scene config."""
        ...

    @property
    def settings(self) -> MotionSettings:
        """The simulator's numerics."""
        ...

    def step(self, count: int = 1) -> None:
        """Advance physics by ``count`` timesteps."""
        ...

    def fastest_vertex(self) -> float:
        """The largest vertex speed (m/s)."""
        ...

    def fault(self) -> str | None:
        """Why the state is broken, or None when it is sound."""
        ...

    def advance_clock(self, seconds: float) -> None:
        """Move the simulated clock on by ``seconds`` without stepping physics."""
        ...


def wrap_yaw(angle: float) -> float:
    """``angle`` wrapped into [-pi, pi)."""
    return float((angle + math.pi) % (2.0 * math.pi) - math.pi)


def gripper_limits(config: SceneDescription, home: FloatArray) -> FloatArray:
    """``(4, 2)`` bounds of ``q``: the surface (and the home point) in x, y; its top to below the camera in z."""
    surface, (x, y) = config.surface, config.camera.look_at
    x0, x1 = x - surface.size_x / 2, x + surface.size_x / 2
    y0, y1 = y - surface.size_y / 2, y + surface.size_y / 2
    z0 = surface.height
    z1 = max(surface.height + 0.9 * config.camera.distance, float(home[2]))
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
    _scene: GripperScene
    attached: int | None
    """Index of the held vertex, or None."""

    @abc.abstractmethod
    def _set(self, q: FloatArray) -> None:
        """Put the fingers at configuration ``q`` without stepping physics (a backend hook)."""

    def _travel(self, goal: FloatArray) -> PrimitiveResult:
        """Move in a straight line (and shortest turn) to ``goal``, stepping physics every timestep.

        Holding nothing, the gripper touches nothing: once the scene has been still (every vertex
        slower than ``settle.velocity`` for ``settle.hold`` s) the rest of the move is not stepped;
        the clock still advances by the whole move.

        Args:
            goal: The ``(x, y, z, yaw)`` configuration to reach.

        Returns:
            The executed ``(K, 4)`` configurations and simulated time; ``failure="simulator_fault"``
            (with the reason) when the state is broken before or during the move.
        """
        scene = self._scene
        fault = scene.fault()
        if fault is not None:
            return PrimitiveResult(success=False, failure="simulator_fault", message=fault)
        start = self.joint_positions()
        delta = goal[:3] - start[:3]
        turn = wrap_yaw(float(goal[3]) - float(start[3]))
        config, settings = scene.config, scene.settings
        stillness = config.settle
        dt = settings.timestep
        duration = max(float(np.linalg.norm(delta)) / config.gripper.speed, abs(turn) / settings.yaw_speed)
        steps = max(1, whole_timesteps(duration, dt))
        s = np.arange(steps + 1) / steps
        trajectory = np.empty((steps + 1, 4))
        trajectory[:, :3] = start[:3] + s[:, None] * delta
        trajectory[:, 3] = (float(start[3]) + s * turn + math.pi) % (2.0 * math.pi) - math.pi
        trajectory[0] = start
        interval = settings.health_interval
        hold = max(1, whole_timesteps(stillness.hold, dt))
        still = 0
        for k in range(1, steps + 1):
            if self.attached is None and still >= hold:
                self._set(trajectory[-1])
                scene.advance_clock((steps - k + 1) * dt)
                break
            self._set(trajectory[k])
            scene.step()
            if self.attached is None:
                still = still + 1 if scene.fastest_vertex() < stillness.velocity else 0
            if k % interval == 0 or k == steps:
                fault = scene.fault()
                if fault is not None:
                    return PrimitiveResult(success=False, failure="simulator_fault", message=fault,
                                           trajectory=trajectory[: k + 1], sim_time=k * dt)
        return PrimitiveResult(success=True, trajectory=trajectory, sim_time=steps * dt)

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

