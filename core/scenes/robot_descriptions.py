"""Robot arm descriptions both backends load: where the files are, the joints, the grasp frame, home.

Only descriptions whose licence allows use are listed, and nothing is vendored: each is read from
the package that ships it.

- ``panda``: the Franka Emika Panda URDF of ``pybullet_data`` (Apache-2.0, installed with
  pybullet). PyBullet loads it as it is; MuJoCo loads it once its ``package://`` mesh paths are
  made absolute (:func:`resolved_urdf`).
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path

from ..errors import InvalidInputError

__all__ = ["ARMS", "ArmDescription", "arm_description", "resolved_urdf"]


@dataclass(frozen=True, kw_only=True)
class ArmDescription:
    """One arm: its description file and what a scene needs to drive it.

    Attributes:
        name: the spec's name for it.
        package: the Python package whose data directory holds the files.
        relative_path: the description file inside that directory.
        arm_joints: the actuated arm joints, base to wrist.
        finger_joints: the gripper's finger joints.
        grasp_frame: the link (URDF) between the fingertips.
        tool_quaternion: rotation ``(w, x, y, z)`` from the grasp-frame link to the tool frame robots
            expose: z up when the fingers point down, like the floating gripper's, so a top-down
            grasp is a pure-yaw pose for every robot.
        finger_open: finger joint value with the gripper open.
        home: arm joint values of the home pose (out of the overhead camera's view when the base
            stands beside the table).
        licence: the description's licence.
    """

    name: str
    package: str
    relative_path: str
    arm_joints: tuple[str, ...]
    finger_joints: tuple[str, ...]
    grasp_frame: str
    tool_quaternion: tuple[float, float, float, float]
    finger_open: float
    home: tuple[float, ...]
    licence: str

    @property
    def path(self) -> Path:
        """The description file.

        Raises:
            InvalidInputError: the package that ships it is not installed.
        """
        spec = importlib.util.find_spec(self.package)
        if spec is None or spec.origin is None:
            raise InvalidInputError(f"arm {self.name!r}: its description ships with the Python package "
                                    f"{self.package!r}, which is not installed (pip install 'manipipe[pybullet]')")
        return Path(spec.origin).parent / self.relative_path


ARMS: dict[str, ArmDescription] = {
    "panda": ArmDescription(
        name="panda", package="pybullet_data", relative_path="franka_panda/panda.urdf",
        arm_joints=tuple(f"panda_joint{i}" for i in range(1, 8)),
        finger_joints=("panda_finger_joint1", "panda_finger_joint2"),
        grasp_frame="panda_grasptarget", tool_quaternion=(0.0, 1.0, 0.0, 0.0), finger_open=0.04,
        home=(0.0, -1.2, 0.0, -2.6, 0.0, 1.5, 0.785), licence="Apache-2.0 (pybullet_data/franka_panda/LICENSE.txt)",
    ),
}
"""The arms a spec can name."""


def arm_description(name: str) -> ArmDescription:
    """The description of arm ``name``.

    Raises:
        InvalidInputError: no such arm (the message lists the valid choices).
    """
    if name not in ARMS:
        raise InvalidInputError(f"arm: unknown arm {name!r} (valid choices: {', '.join(sorted(ARMS))})")
    return ARMS[name]


def resolved_urdf(description: ArmDescription) -> str:
    """The URDF text with every ``package://`` path made absolute (MuJoCo resolves no packages)."""
    path = description.path
    return path.read_text(encoding="utf-8").replace("package://", f"{path.parent}/")
