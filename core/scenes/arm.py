"""What an arm does the same on every engine: IK, limits, path execution, Cartesian moves, fingers.

:class:`ArmRobot` is the :class:`~manipipe.core.interfaces.robot.Robot` planners and primitives
drive. A backend supplies the kinematics (a :class:`~manipipe.core.kinematics.KinematicModel`
that never disturbs its live scene) and a few hooks: read and command the joints, step its
physics with the arm held where it is commanded, query collisions, list what the fingers may
catch, attach and release it.

- The arm is position-controlled exactly: along a path its joints are set every timestep
  (time-parametrised at ``joint_speed`` for the fastest joint), while the physics of everything
  else, and of what it holds, is stepped.
- ``is_state_valid`` (a planner's validity checker) asks for ``clearance`` between the arm and
  everything else: a planner checks motions at a finite resolution, and the clearance keeps
  what happens between two checks from clipping an obstacle; ``is_collision_free`` is the strict
  test (no penetration).
- ``close_gripper`` attaches the nearest graspable thing only if it lies between the fingers (in
  the tool frame: across the opening, within the finger width and length).
"""

from __future__ import annotations

import abc
import itertools
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..errors import InvalidInputError
from ..interfaces.robot import Robot
from ..kinematics import KinematicModel, cartesian_path, matrix_to_quaternion, quaternion_to_matrix
from ..types import FloatArray, GripperResult, Pose, PrimitiveResult
from .robot_descriptions import ArmDescription, solve_arm_ik

__all__ = ["ArmRobot", "FingerBox", "ready_home"]

_LIMIT_TOL = 1e-9
_PIECE = 0.05
"""Longest joint change (rad) of one timed piece of a path."""


@dataclass(frozen=True, kw_only=True)
class FingerBox:
    """Where a point counts as between the fingers, in the tool frame (metres, half extents)."""

    across: float = 0.04
    width: float = 0.012
    length: float = 0.03


class ArmRobot(Robot):
    """An arm of a simulated scene; joint space is its arm joints (fingers apart).

    Args:
        description: the arm's description.
        kinematics: FK and the tool frame's Jacobian, evaluated off the live scene.
        home: the home configuration (out of the camera's view).
        timestep: the host's physics timestep (s).
        joint_speed: the fastest joint's speed along a path (rad/s).
        tool_speed: the tool frame's fastest speed along a path (m/s): what is held is not yanked.
        fingers: what counts as between the fingers.
        clearance: metres an arm link keeps from everything else in a valid configuration.
        seed: seed of the IK restarts.
    """

    kind: Literal["floating_gripper", "arm"] = "arm"

    def __init__(self, description: ArmDescription, kinematics: KinematicModel, *, home: FloatArray,
                 timestep: float, joint_speed: float = 1.0, tool_speed: float = 0.25,
                 fingers: FingerBox | None = None,
                 clearance: float = 0.01, seed: int = 0) -> None:
        self.description = description
        self._kinematics = kinematics
        self.home = np.asarray(home, dtype=float)
        self.timestep = float(timestep)
        self.joint_speed = float(joint_speed)
        self.tool_speed = float(tool_speed)
        self.fingers = fingers or FingerBox(across=description.finger_open)
        self.clearance = float(clearance)
        self.rng = np.random.default_rng(seed)
        self.attached: str | None = None
        self._finger_value = description.finger_open

    # ------------------------------------------------------------------ backend hooks
    @abc.abstractmethod
    def _read_joints(self) -> FloatArray:
        """The arm's joint values in the live scene."""

    @abc.abstractmethod
    def _command(self, q: FloatArray, velocity: FloatArray, fingers: float) -> None:
        """Put the arm at ``q`` moving at ``velocity`` and the fingers at ``fingers`` in the live scene."""

    @abc.abstractmethod
    def _step(self) -> None:
        """One physics timestep of the live scene, the arm held where it is commanded."""

    @abc.abstractmethod
    def _fault(self) -> str | None:
        """The live scene's fault, or None."""

    @abc.abstractmethod
    def _clear(self, q: FloatArray, clearance: float) -> bool:
        """No arm link within ``clearance`` (m; 0: penetrating) of anything else, none in another arm link."""

    @abc.abstractmethod
    def _graspable(self) -> tuple[FloatArray, list[str]]:
        """Positions ``(K, 3)`` and names of what the fingers may catch."""

    @abc.abstractmethod
    def _attach(self, index: int, offset: FloatArray) -> None:
        """Hold graspable thing ``index`` where it is: at ``offset`` (m) in the grasp link's frame."""

    @abc.abstractmethod
    def _release(self) -> None:
        """Let go of what is held."""

    def reseed(self, seed: int) -> None:
        """Restart the IK restarts' generator from ``seed`` (every scene reset does, with the reset's seed)."""
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xA43]))

    # ------------------------------------------------------------------ kinematics
    @property
    def joint_limits(self) -> FloatArray:
        """``(dof, 2)`` joint bounds."""
        return self._kinematics.joint_limits

    @property
    def kinematics(self) -> KinematicModel:
        """FK and the tool frame's Jacobian, evaluated off the live scene."""
        return self._kinematics

    def joint_positions(self) -> FloatArray:
        """The arm's current joint values."""
        return self._read_joints()

    def forward_kinematics(self, q: FloatArray) -> Pose:
        """The tool-frame pose at ``q``."""
        position, rotation = self._kinematics.forward(np.asarray(q, dtype=float))
        return Pose(position=position, quaternion=matrix_to_quaternion(rotation))

    def end_effector_pose(self) -> Pose:
        """The tool frame's pose now."""
        return self.forward_kinematics(self.joint_positions())

    def inverse_kinematics(self, pose: Pose, *, seed: FloatArray | None = None) -> FloatArray | None:
        """A configuration within 0.1 mm and 1 mrad of ``pose``, or None.

        Damped least squares; the arm's IK escapes, then restarts
        (:func:`~manipipe.core.scenes.robot_descriptions.solve_arm_ik`).
        """
        start = self.joint_positions() if seed is None else np.asarray(seed, dtype=float)
        solution = solve_arm_ik(self.description, self._kinematics, pose, seed=start, rng=self.rng)
        return solution.q if solution.success else None

    # ------------------------------------------------------------------ collision checking
    def _within_limits(self, q: FloatArray) -> bool:
        values = np.asarray(q, dtype=float)
        limits = self.joint_limits
        return bool(values.shape == (self.dof,) and np.all(np.isfinite(values))
                    and np.all(values >= limits[:, 0] - _LIMIT_TOL) and np.all(values <= limits[:, 1] + _LIMIT_TOL))

    def is_state_valid(self, q: FloatArray) -> bool:
        """Inside the limits, every link ``clearance`` from everything else in the scene, no self-collision."""
        return self._within_limits(q) and self._clear(np.asarray(q, dtype=float), self.clearance)

    def is_collision_free(self, q: FloatArray) -> bool:
        """Inside the limits and no link penetrating anything (the strict test, no clearance)."""
        return self._within_limits(q) and self._clear(np.asarray(q, dtype=float), 0.0)

    def is_path_collision_free(self, path: FloatArray, *, resolution: float) -> bool:
        """The strict test every ``resolution`` (joint-space distance) along each segment of ``path``."""
        for a, b in itertools.pairwise(np.asarray(path, dtype=float)):
            steps = max(1, math.ceil(float(np.linalg.norm(b - a)) / resolution))
            if not all(self.is_collision_free(a + t * (b - a)) for t in np.linspace(0.0, 1.0, steps + 1)):
                return False
        return True

    # ------------------------------------------------------------------ motion
    def place(self, q: FloatArray) -> None:
        """Put the arm at ``q`` at once, at rest, fingers open and holding nothing (a scene reset)."""
        self.open_gripper()
        self._command(np.asarray(q, dtype=float), np.zeros(self.dof), self._finger_value)

    def execute_path(self, path: FloatArray) -> PrimitiveResult:
        """Follow ``path`` (``(K, dof)``), stepping physics.

        No joint moves faster than ``joint_speed`` and the tool frame no faster than ``tool_speed``: each
        segment is cut into pieces of at most 0.05 rad, each timed by the slower of the two limits.
        """
        waypoints = np.asarray(path, dtype=float)
        if waypoints.ndim != 2 or waypoints.shape[1] != self.dof or len(waypoints) == 0:
            return PrimitiveResult(success=False, failure="bad_path",
                                   message=f"a path must be (K, {self.dof}) joint values, got {waypoints.shape}")
        dt = self.timestep
        current = self.joint_positions()
        tool = self._kinematics.forward(current)[0]
        executed = [current]
        steps_done = 0
        for target in waypoints:
            begin = current
            pieces = max(1, math.ceil(float(np.max(np.abs(target - begin))) / _PIECE))
            for piece in range(1, pieces + 1):
                end = begin + (target - begin) * (piece / pieces) if piece < pieces else target
                reached = self._kinematics.forward(end)[0]
                duration = max(float(np.max(np.abs(end - current))) / self.joint_speed,
                               float(np.linalg.norm(reached - tool)) / self.tool_speed)
                steps = max(1, math.ceil(duration / dt - 1e-9))
                velocity = (end - current) / (steps * dt)
                for k in range(1, steps + 1):
                    self._command(current + (end - current) * (k / steps), velocity, self._finger_value)
                    self._step()
                steps_done += steps
                current, tool = end, reached
            executed.append(target)
            fault = self._fault()
            if fault is not None:
                return PrimitiveResult(success=False, failure="simulator_fault", message=fault,
                                       trajectory=np.asarray(executed), sim_time=steps_done * dt)
        self._command(current, np.zeros(self.dof), self._finger_value)
        return PrimitiveResult(success=True, trajectory=np.asarray(executed), sim_time=steps_done * dt)

    def move_to(self, pose: Pose, *, linear: bool = False) -> PrimitiveResult:
        """Move the tool frame to ``pose``: along a Cartesian line when ``linear``, else a joint-space line."""
        start = self.joint_positions()
        if linear:
            line = cartesian_path(self._kinematics, start, pose, rng=self.rng)
            if line.path is None:
                return PrimitiveResult(success=False, failure=f"plan_{line.failure}",
                                       message=f"the straight line breaks at waypoint {line.failed_at}")
            return self.execute_path(line.path)
        goal = self.inverse_kinematics(pose, seed=start)
        if goal is None:
            return PrimitiveResult(success=False, failure="plan_no_ik_solution", message="the pose is out of reach")
        return self.execute_path(np.stack([start, goal]))

    def go_home(self) -> PrimitiveResult:
        """Move to the home configuration along a joint-space line."""
        return self.execute_path(self.home[None])

    # ------------------------------------------------------------------ fingers
    def _set_fingers(self, value: float) -> None:
        self._finger_value = float(value)
        q = self.joint_positions()
        self._command(q, np.zeros(self.dof), self._finger_value)

    def close_gripper(self) -> GripperResult:
        """Close the fingers; attach the nearest graspable thing only if it lies between them."""
        if self.attached is not None:
            return GripperResult(attached=self.attached, message="already holding it")
        positions, names = self._graspable()
        pose = self.end_effector_pose()
        local = (np.asarray(positions, dtype=float).reshape(-1, 3) - pose.position) @ quaternion_to_matrix(
            pose.quaternion)
        box = self.fingers
        inside = ((np.abs(local[:, 1]) <= box.across) & (np.abs(local[:, 0]) <= box.width)
                  & (np.abs(local[:, 2]) <= box.length))
        self._set_fingers(0.0)
        if not inside.any():
            nearest = float(np.min(np.linalg.norm(local, axis=1))) if len(local) else math.inf
            return GripperResult(attached=None, message=f"void grasp: nothing between the fingers (nearest "
                                                        f"{nearest * 1000:.1f} mm from the tool frame)")
        index = int(np.flatnonzero(inside)[np.argmin(np.linalg.norm(local[inside], axis=1))])
        link_rotation = quaternion_to_matrix(np.asarray(self.description.tool_quaternion, dtype=float))
        self._attach(index, link_rotation @ local[index])
        self.attached = names[index]
        return GripperResult(attached=names[index],
                             message=f"holding {names[index]} ({np.linalg.norm(local[index]) * 1000:.1f} mm from "
                                     "the tool frame)")

    def open_gripper(self) -> None:
        """Open the fingers and let go."""
        self._release()
        self.attached = None
        self._set_fingers(self.description.finger_open)


def ready_home(robot: ArmRobot, pose: tuple[float, float, float, float]) -> FloatArray:
    """The configuration of a home given as a top-down tool pose, solved by IK from the robot's folded home.

    Raises:
        InvalidInputError: no collision-free configuration reaches it.
    """
    from ..types import Pose

    q = robot.inverse_kinematics(Pose.from_xyz_yaw(*pose), seed=robot.home)
    if q is None or not robot.is_state_valid(q):
        raise InvalidInputError(f"arm.home_pose {tuple(pose)}: the {robot.description.name} cannot reach it "
                                "without a collision")
    return q
