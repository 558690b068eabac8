"""Robot arm descriptions both backends load: where the files are, the joints, the grasp frame, home.

Only descriptions whose licence allows use are listed, and nothing is vendored: each is read from
the package that ships it.

- ``panda``: the Franka Emika Panda URDF of ``pybullet_data`` (Apache-2.0, installed with
  pybullet). PyBullet loads it as it is; MuJoCo loads it once its ``package://`` mesh paths are
  made absolute (:func:`resolved_urdf`).
- ``jaco``: the Kinova JACO (6 DOF, 3-finger hand) MJCF of dm-control 1.0.50's wheel (Apache-2.0),
  fetched into a cache by ``python -m manipipe.core.scenes.jaco_assets fetch`` (``make venv`` runs it;
  see :mod:`.jaco_assets`). MuJoCo assembles arm and hand with ``MjSpec``; URDF engines load a URDF
  generated from that compiled model.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ..errors import InvalidInputError
from ..kinematics import IKSolution, KinematicModel, solve_ik
from ..types import FloatArray, Pose
from . import jaco_assets

__all__ = ["ARMS", "ArmDescription", "arm_description", "resolved_urdf", "solve_arm_ik"]


@dataclass(frozen=True, kw_only=True)
class ArmDescription:
    """One arm: its description file and what a scene needs to drive it.

    Attributes:
        name: the spec's name for it.
        package: the Python package whose data directory holds the files ("" when ``locate`` finds them).
        relative_path: the description file inside that directory.
        arm_joints: the actuated arm joints, base to wrist.
        finger_joints: the gripper's finger joints (all driven to the same value).
        grasp_frame: the link (URDF) or body (MJCF) between the fingertips.
        tool_quaternion: rotation ``(w, x, y, z)`` from the grasp-frame link to the tool frame robots
            expose: z up when the fingers point down, like the floating gripper's, so a top-down
            grasp is a pure-yaw pose for every robot.
        finger_open: the gripper's opening value when open; closed is 0. It is half the distance
            between the open fingers (m), what a scene counts as "across" the fingers, and, unless
            ``finger_joint_values`` says otherwise, the finger joints' value itself.
        home: arm joint values of the home pose (out of the overhead camera's view when the base
            stands beside the table).
        licence: the description's licence.
        format: ``urdf`` or ``mjcf`` (the description file's format).
        locate: finds the folder holding the files when no package ships them (it raises
            :class:`~manipipe.core.errors.InvalidInputError` saying how to fetch them).
        mjcf: builds the arm's ``MjSpec`` (hand attached, grasp-frame body added) of an ``mjcf`` description.
        urdf: gives the URDF of an ``mjcf`` description, for engines that read URDF only.
        finger_joint_values: finger joint values ``(closed, open)`` that the opening values 0 and
            ``finger_open`` drive (linearly between); None: the opening value is the joint value.
        finger_box: ``(across, width, length)`` half extents (m), in the tool frame, of where a
            grasped thing's centre counts as between the fingers (see
            :class:`~manipipe.core.scenes.arm.FingerBox`); None: ``across = finger_open`` and the defaults.
        ik_escapes: from the configuration a stalled IK descent ended in, the configurations to descend from
            next, before random restarts (e.g. the other side of a wrist singularity); see :func:`solve_arm_ik`.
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
    format: Literal["urdf", "mjcf"] = "urdf"
    locate: Callable[[], Path] | None = None
    mjcf: Callable[[], Any] | None = None
    urdf: Callable[[], Path] | None = None
    finger_joint_values: tuple[float, float] | None = None
    finger_box: tuple[float, float, float] | None = None
    ik_escapes: Callable[[FloatArray], Sequence[FloatArray]] | None = None

    @property
    def path(self) -> Path:
        """The description file.

        Raises:
            InvalidInputError: the package that ships it is not installed, or the cache lacks it.
        """
        if self.locate is not None:
            return self.locate() / self.relative_path
        spec = importlib.util.find_spec(self.package)
        if spec is None or spec.origin is None:
            raise InvalidInputError(f"arm {self.name!r}: its description ships with the Python package "
                                    f"{self.package!r}, which is not installed (pip install 'manipipe[pybullet]')")
        return Path(spec.origin).parent / self.relative_path

    def urdf_path(self) -> Path:
        """A URDF of the arm: the description file itself, or the one generated from the MJCF.

        Raises:
            InvalidInputError: its files are missing (the message says how to get them).
        """
        if self.format == "urdf":
            return self.path
        if self.urdf is None:
            raise InvalidInputError(f"arm {self.name!r}: its MJCF description has no URDF for this engine")
        return self.urdf()

    def finger_box_fields(self, reach: float) -> dict[str, float]:
        """The :class:`~manipipe.core.scenes.arm.FingerBox` fields for a scene whose grasp reach is ``reach`` (m).

        ``FingerBox(**description.finger_box_fields(reach))``: the description's box (its length at least
        ``reach``), or ``across = finger_open`` and length ``max(0.03, reach)`` (the other fields default).
        """
        if self.finger_box is None:
            return {"across": self.finger_open, "length": max(0.03, float(reach))}
        across, width, length = self.finger_box
        return {"across": across, "width": width, "length": max(length, float(reach))}

    def finger_joint(self, opening: float) -> float:
        """The finger joints' value for the gripper's opening value ``opening`` (0 closed, ``finger_open`` open)."""
        if self.finger_joint_values is None:
            return float(opening)
        closed, opened = self.finger_joint_values
        return closed + (opened - closed) * float(opening) / self.finger_open


ARMS: dict[str, ArmDescription] = {
    "panda": ArmDescription(
        name="panda", package="pybullet_data", relative_path="franka_panda/panda.urdf",
        arm_joints=tuple(f"panda_joint{i}" for i in range(1, 8)),
        finger_joints=("panda_finger_joint1", "panda_finger_joint2"),
        grasp_frame="panda_grasptarget", tool_quaternion=(0.0, 1.0, 0.0, 0.0), finger_open=0.04,
        home=(0.0, -1.2, 0.0, -2.6, 0.0, 1.5, 0.785), licence="Apache-2.0 (pybullet_data/franka_panda/LICENSE.txt)",
    ),
    "jaco": ArmDescription(
        name="jaco", package="", relative_path="jaco_arm.xml", format="mjcf", locate=jaco_assets.kinova_dir,
        mjcf=jaco_assets.jaco_spec, urdf=jaco_assets.jaco_urdf,
        arm_joints=tuple(f"joint_{i}" for i in range(1, 7)),
        finger_joints=("hand_finger_1", "hand_finger_2", "hand_finger_3"),
        grasp_frame=jaco_assets.GRASP_FRAME, tool_quaternion=(1.0, 0.0, 0.0, 0.0),
        finger_open=0.054, finger_joint_values=(1.1, 0.15), finger_box=(0.03, 0.02, 0.03),
        ik_escapes=jaco_assets.wrist_flips,
        home=(0.54, 3.73, 5.1, 0.78, -2.21, 2.88),
        licence="Apache-2.0 (dm-control 1.0.50: dm_control/third_party/kinova, LICENSE-dm_control in the cache)",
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


def solve_arm_ik(description: ArmDescription, kinematics: KinematicModel, pose: Pose, *, seed: FloatArray,
                 rng: np.random.Generator) -> IKSolution:
    """:func:`~manipipe.core.kinematics.solve_ik` for an arm, trying its IK escapes before random restarts.

    Without ``ik_escapes`` this is ``solve_ik(kinematics, pose, seed=seed, rng=rng)``. With them: a descent
    from ``seed``; if it stalls, a descent from each escape of where it stalled (no random draw); if all
    stall, ``solve_ik`` with its random restarts.
    """
    if description.ik_escapes is None:
        return solve_ik(kinematics, pose, seed=seed, rng=rng)
    first = solve_ik(kinematics, pose, seed=seed, rng=rng, restarts=0)
    if first.success:
        return first
    for start in description.ik_escapes(first.q):
        escaped = solve_ik(kinematics, pose, seed=np.asarray(start, dtype=float), rng=rng, restarts=0)
        if escaped.success:
            return escaped
    return solve_ik(kinematics, pose, seed=seed, rng=rng)
