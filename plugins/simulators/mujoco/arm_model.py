"""Arms in MuJoCo: a description's URDF or MJCF compiled through ``MjSpec``, and its kinematics.

MuJoCo reads URDF directly once ``package://`` paths are absolute; an MJCF description builds its own
``MjSpec`` (e.g. the JACO: arm, hand attached at the wrist, a grasp-frame body). The arm is attached
to a parent MJCF spec (whose compiler keeps static links), so the fixed grasp-frame link survives as
a body whose pose the kinematics reads. :class:`MujocoArmKinematics` evaluates forward kinematics and the
grasp frame's Jacobian (``mj_jacBody``) on a private ``MjData``, so IK never disturbs a live scene.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from manipipe.core.kinematics import quaternion_to_matrix
from manipipe.core.scenes.robot_descriptions import ArmDescription, resolved_urdf
from manipipe.core.types import FloatArray

from .rendering import import_mujoco

__all__ = ["MujocoArmKinematics", "arm_spec", "standalone_arm_model"]

mujoco = import_mujoco()


def arm_spec(description: ArmDescription) -> Any:
    """The arm's ``MjSpec``: parsed from its URDF (meshes by absolute path), or built by its MJCF loader.

    Raises:
        InvalidInputError: the description's files are missing (the message says how to get them).
        ValueError: an MJCF description without a loader.
    """
    if description.format == "mjcf":
        if description.mjcf is None:
            raise ValueError(f"arm {description.name!r}: an MJCF description needs its loader (ArmDescription.mjcf)")
        return description.mjcf()
    return mujoco.MjSpec.from_string(resolved_urdf(description))


def standalone_arm_model(description: ArmDescription, *, prefix: str = "arm/") -> Any:
    """A compiled model of the arm alone, fixed at the world origin (for kinematics and tests)."""
    parent = mujoco.MjSpec.from_string('<mujoco model="arm"><worldbody/></mujoco>')
    parent.attach(arm_spec(description), frame=parent.worldbody.add_frame(), prefix=prefix)
    return parent.compile()


class MujocoArmKinematics:
    """Forward kinematics and the grasp-frame Jacobian of an arm in a compiled model.

    Args:
        model: a compiled ``MjModel`` holding the arm (alone or in a scene).
        description: the arm's description (joint and grasp-frame names).
        prefix: the prefix its names were attached with.
    """

    def __init__(self, model: Any, description: ArmDescription, *, prefix: str = "arm/") -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        obj = mujoco.mjtObj
        joints = [mujoco.mj_name2id(model, obj.mjOBJ_JOINT, prefix + name) for name in description.arm_joints]
        if min(joints) < 0:
            raise RuntimeError(f"the model lacks the arm joints {description.arm_joints} (prefix {prefix!r})")
        self.body = mujoco.mj_name2id(model, obj.mjOBJ_BODY, prefix + description.grasp_frame)
        if self.body < 0:
            raise RuntimeError(f"the model lacks the grasp-frame body {prefix + description.grasp_frame!r}")
        self.qpos = np.array([model.jnt_qposadr[j] for j in joints], dtype=np.int64)
        self.dofs = np.array([model.jnt_dofadr[j] for j in joints], dtype=np.int64)
        limited = np.array([bool(model.jnt_limited[j]) for j in joints])
        ranges = np.array([model.jnt_range[j] for j in joints], dtype=float)
        ranges[~limited] = [-2.0 * np.pi, 2.0 * np.pi]  # a continuous joint: one turn either way
        ranges.setflags(write=False)
        self._limits = ranges
        self._tool = quaternion_to_matrix(np.asarray(description.tool_quaternion, dtype=float))
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))

    @property
    def joint_limits(self) -> FloatArray:
        """``(dof, 2)`` joint bounds (continuous joints get +-2 pi)."""
        return self._limits

    def _place(self, q: FloatArray) -> None:
        self.data.qpos[self.qpos] = q
        mujoco.mj_kinematics(self.model, self.data)

    def forward(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Tool-frame position and rotation matrix at ``q``."""
        self._place(q)
        return (np.array(self.data.xpos[self.body], dtype=float),
                np.array(self.data.xmat[self.body], dtype=float).reshape(3, 3) @ self._tool)

    def jacobian(self, q: FloatArray) -> FloatArray:
        """``(6, dof)`` world-frame Jacobian of the grasp frame's origin (linear, then angular)."""
        self._place(q)
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_jacBody(self.model, self.data, self._jacp, self._jacr, self.body)
        return np.vstack([self._jacp[:, self.dofs], self._jacr[:, self.dofs]])
