"""The floating gripper of the MuJoCo rope scene: a mocap body that grasps rope vertices.

Configuration ``q = (x, y, z, yaw)`` of the fingers' point (the grasp frame), top-down. Moving
steps physics: the mocap body advances at ``gripper.speed`` (and ``yaw_speed``) one timestep at a
time, so a held vertex is dragged through the rope's dynamics. Closing the fingers attaches the
nearest rope vertex within ``gripper.reach`` with the scene's ``connect`` equality, re-targeted to
that vertex's body; nothing within reach is a void grasp.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from manipipe.core.scenes.floating_gripper import FloatingGripper, gripper_limits
from manipipe.core.types import FloatArray, GripperResult, Pose, PrimitiveResult

if TYPE_CHECKING:
    from .simulator import MujocoScene

__all__ = ["MujocoFloatingGripper"]



class MujocoFloatingGripper(FloatingGripper):
    """A top-down floating gripper (mocap body, no collision) with a vertex-grasping ``connect`` equality.

    Args:
        scene: the live scene it belongs to.
    """

    _scene: MujocoScene

    def __init__(self, scene: MujocoScene) -> None:
        self._scene = scene
        self._limits = gripper_limits(scene.config, scene.cable_model.home)
        self.attached: int | None = None
        """Index of the held cable vertex, or None."""
        self.vertex_prefix = scene.config.cable_name

    # ------------------------------------------------------------------ kinematics
    @property
    def joint_limits(self) -> FloatArray:
        """``(4, 2)`` bounds of ``(x, y, z, yaw)``: the table (and home) in x, y; table top to below the camera."""
        return self._limits

    def joint_positions(self) -> FloatArray:
        """The current ``(x, y, z, yaw)``."""
        pose = self.end_effector_pose()
        return np.array([*pose.position, pose.yaw])

    def end_effector_pose(self) -> Pose:
        """The fingers' point and top-down orientation (the mocap body's pose)."""
        rm, data = self._scene.cable_model, self._scene.data
        return Pose(position=np.array(data.mocap_pos[rm.gripper_mocap], dtype=float),
                    quaternion=np.array(data.mocap_quat[rm.gripper_mocap], dtype=float))

    def _set(self, q: FloatArray) -> None:
        rm, data = self._scene.cable_model, self._scene.data
        data.mocap_pos[rm.gripper_mocap] = q[:3]
        half = 0.5 * float(q[3])  # a pure yaw quaternion (w, x, y, z), set every physics step: no Pose object
        data.mocap_quat[rm.gripper_mocap] = (math.cos(half), 0.0, 0.0, math.sin(half))

    # ------------------------------------------------------------------ fingers
    def close_gripper(self) -> GripperResult:
        """Attach the rope vertex nearest the fingers if it is within ``gripper.reach``; else a void grasp."""
        scene = self._scene
        if self.attached is not None:
            return GripperResult(attached=f"{self.vertex_prefix}_{self.attached}",
                                 message="already holding this vertex")
        fingers = np.asarray(scene.data.mocap_pos[scene.cable_model.gripper_mocap], dtype=float)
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
        rm, model, data = scene.cable_model, scene.model, scene.data
        eq = rm.grasp_eq
        data.eq_active[eq] = 0
        model.eq_obj2id[eq] = rm.vertex_bodies[index]
        model.eq_data[eq, :6] = 0.0
        data.eq_active[eq] = 1
        self.attached = index
        return GripperResult(attached=f"{self.vertex_prefix}_{index}",
                             message=f"holding rope vertex {index} ({distances[index] * 1000:.1f} mm from the fingers)")

    def open_gripper(self) -> None:
        """Let go of the held vertex (if any)."""
        scene = self._scene
        scene.data.eq_active[scene.cable_model.grasp_eq] = 0
        self.attached = None

    def go_home(self) -> PrimitiveResult:
        """Park above the table's far edge, out of the camera's view.

        Holding nothing, the gripper touches nothing (no collision), so it moves there at once
        without stepping physics; holding a vertex, it travels there like :meth:`move_to`.
        """
        home = np.array([*self._scene.cable_model.home, 0.0])
        if self.attached is not None:
            return self._travel(home)
        start = self.joint_positions()
        self._set(home)
        return PrimitiveResult(success=True, trajectory=np.stack([start, home]), sim_time=0.0)
