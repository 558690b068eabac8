"""The floating gripper of the PyBullet rope scene: a "magic" point that grasps rope vertices.

The same robot as the MuJoCo backend's :class:`~manipipe.plugins.simulators.mujoco.gripper.MujocoFloatingGripper`:
configuration ``q = (x, y, z, yaw)`` of the fingers' point (the grasp frame), top-down, the same
limits, the same speeds. The gripper has no body (it touches nothing and is never drawn); moving
steps physics one timestep at a time at ``gripper.speed`` (and ``yaw_speed``), and a held vertex is
pulled along by a world point-to-point constraint whose pivot follows the fingers. Closing the
fingers attaches the nearest rope vertex within ``gripper.reach``; nothing within reach is a void
grasp.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from manipipe.core.scenes.floating_gripper import FloatingGripper, gripper_limits
from manipipe.core.types import FloatArray, GripperResult, Pose, PrimitiveResult

from .model import import_pybullet

if TYPE_CHECKING:
    from .simulator import PybulletScene

__all__ = ["PybulletFloatingGripper"]

p = import_pybullet()



class PybulletFloatingGripper(FloatingGripper):
    """A top-down floating gripper with a vertex-grasping point-to-point constraint.

    Args:
        scene: the live scene it belongs to.
    """

    _scene: PybulletScene

    def __init__(self, scene: PybulletScene) -> None:
        self._scene = scene
        self._limits = gripper_limits(scene.config, scene.world.home)
        self._q = np.array([*scene.world.home, 0.0])
        self._constraint: int | None = None
        self.attached: int | None = None
        """Index of the held cable vertex, or None."""
        self.vertex_prefix = scene.config.cable_name

    def _reset(self) -> None:
        """Let go and park at home (a scene reset)."""
        self.open_gripper()
        self._q = np.array([*self._scene.world.home, 0.0])

    # ------------------------------------------------------------------ kinematics
    @property
    def joint_limits(self) -> FloatArray:
        """``(4, 2)`` bounds of ``(x, y, z, yaw)``: the table (and home) in x, y; table top to below the camera."""
        return self._limits

    def joint_positions(self) -> FloatArray:
        """The current ``(x, y, z, yaw)``."""
        return self._q.copy()

    def end_effector_pose(self) -> Pose:
        """The fingers' point and top-down orientation."""
        x, y, z, yaw = (float(v) for v in self._q)
        return Pose.from_xyz_yaw(x, y, z, yaw=yaw)

    def _set(self, q: FloatArray) -> None:
        self._q = np.array(q, dtype=float)
        if self._constraint is not None:
            scene = self._scene
            p.changeConstraint(self._constraint, jointChildPivot=self._q[:3].tolist(),
                               maxForce=scene.settings.grasp_max_force, physicsClientId=scene.client)

    # ------------------------------------------------------------------ fingers
    def close_gripper(self) -> GripperResult:
        """Attach the rope vertex nearest the fingers if it is within ``gripper.reach``; else a void grasp.

        The held vertex is pulled onto the fingers' point by a world point-to-point constraint on
        the capsule that starts at it (the last capsule's end for the last vertex).
        """
        scene = self._scene
        if self.attached is not None:
            return GripperResult(attached=f"{self.vertex_prefix}_{self.attached}",
                                 message="already holding this vertex")
        fingers = self._q[:3]
        vertices = scene.vertices()
        if not len(vertices):
            return GripperResult(attached=None, message="void grasp: nothing in the scene can be grasped")
        distances = np.linalg.norm(vertices - fingers, axis=1)
        if not np.all(np.isfinite(distances)):
            return GripperResult(attached=None, message="the rope state is not finite")
        index = int(np.argmin(distances))
        reach = scene.config.gripper.reach
        if distances[index] > reach:
            return GripperResult(attached=None, message=f"void grasp: the nearest rope vertex is "
                                                        f"{distances[index]:.3f} m away (reach {reach:.3f} m)")
        world, settings = scene.world, scene.settings
        segment = min(index, len(world.capsules) - 1)
        pivot = [0.0, 0.0, -world.half_length if index < len(world.capsules) else world.half_length]
        constraint = p.createConstraint(int(world.capsules[segment]), -1, -1, -1, p.JOINT_POINT2POINT,
                                        [0.0, 0.0, 0.0], pivot, fingers.tolist(), physicsClientId=scene.client)
        p.changeConstraint(constraint, maxForce=settings.grasp_max_force, physicsClientId=scene.client)
        self._constraint = int(constraint)
        self.attached = index
        return GripperResult(attached=f"{self.vertex_prefix}_{index}",
                             message=f"holding rope vertex {index} ({distances[index] * 1000:.1f} mm from the fingers)")

    def open_gripper(self) -> None:
        """Let go of the held vertex (if any)."""
        constraint, self._constraint = self._constraint, None
        self.attached = None
        if constraint is not None and not self._scene.closed:
            p.removeConstraint(constraint, physicsClientId=self._scene.client)

    def go_home(self) -> PrimitiveResult:
        """Park above the table's far edge, out of the camera's view.

        Holding nothing, the gripper touches nothing, so it moves there at once without stepping
        physics; holding a vertex, it travels there like :meth:`move_to`.
        """
        home = np.array([*self._scene.world.home, 0.0])
        if self.attached is not None:
            return self._travel(home)
        start = self.joint_positions()
        self._set(home)
        return PrimitiveResult(success=True, trajectory=np.stack([start, home]), sim_time=0.0)
