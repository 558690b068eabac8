"""A robot arm in a MuJoCo scene: kinematics, collision checking, path execution, fingers.

The arm is attached to a scene's ``MjSpec`` by :func:`add_arm` (its links gravity-compensated, its
geoms colliding with the table, obstacles and itself but not with the rope). :class:`MujocoArm` is
the :class:`~manipipe.core.interfaces.robot.Robot` planners and primitives drive:

- kinematics and IK on a private ``MjData`` (:class:`~.arm_model.MujocoArmKinematics`,
  :func:`manipipe.core.kinematics.solve_ik`), so planning never disturbs the live scene;
- ``is_state_valid``: inside the joint limits, and no penetrating contact of an arm geom in a
  private ``MjData`` holding the scene's current state with the arm at ``q`` (the scene's
  collision checker, as OMPL's validity checker);
- ``execute_path``: the arm is position-controlled exactly (kinematically: its joints are set
  every timestep along the path, time-parametrised at ``joint_speed``), while the physics of
  everything else, and of what it holds, is stepped;
- ``close_gripper``: attaches the nearest rope vertex only if it lies between the fingers (in
  the grasp frame: across the opening, within the finger width and length).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np

from manipipe.core.interfaces.robot import Robot
from manipipe.core.kinematics import KinematicModel, cartesian_path, quaternion_to_matrix, solve_ik
from manipipe.core.scenes.robot_descriptions import ArmDescription
from manipipe.core.types import FloatArray, GripperResult, Pose, PrimitiveResult

from .arm_model import MujocoArmKinematics, arm_spec
from .rendering import import_mujoco

__all__ = ["ARM_COLLISION_BIT", "GRASP_EQUALITY", "ArmHost", "FingerBox", "MujocoArm", "add_arm"]

mujoco = import_mujoco()

ARM_COLLISION_BIT = 2
"""The contype / conaffinity bit arm geoms collide through; the table and obstacles carry it in conaffinity."""

GRASP_EQUALITY = "arm_grasp"
"""Name of the inactive ``connect`` equality :func:`add_arm` adds; closing the fingers re-targets it."""

_LIMIT_TOL = 1e-9
_PENETRATION = 1e-4
"""A contact deeper than this (m) is a collision."""
DETECTION_MARGIN = 0.03
"""Arm geoms report contacts this far out (m), inactive in the physics (gap = margin), so clearances up to it
can be checked."""


class ArmHost(Protocol):
    """The live scene an arm lives in."""

    model: Any
    data: Any

    def step(self, count: int = 1) -> None:
        """Advance physics by ``count`` timesteps."""
        ...

    def fault(self) -> str | None:
        """A simulator fault (non-finite state, instability), or None."""
        ...

    def graspable(self) -> tuple[FloatArray, list[int], list[str]]:
        """Positions ``(K, 3)``, body ids and names of what the fingers may catch (rope vertices, objects)."""
        ...


@dataclass(frozen=True, kw_only=True)
class FingerBox:
    """Where a point counts as between the fingers, in the grasp frame (metres, half extents)."""

    across: float = 0.04
    width: float = 0.012
    length: float = 0.03


def add_arm(spec: Any, description: ArmDescription, *, base: FloatArray, yaw: float = 0.0,
            prefix: str = "arm/") -> None:
    """Attach the arm to ``spec`` with its base at ``base`` turned by ``yaw`` about z.

    Its bodies are gravity-compensated (it is position-controlled), its geoms collide through
    :data:`ARM_COLLISION_BIT` only, the two fingers do not collide with each other, and an inactive
    ``connect`` equality named :data:`GRASP_EQUALITY` holds what the fingers catch.
    """
    child = arm_spec(description)
    for geom in child.geoms:
        geom.contype = ARM_COLLISION_BIT
        geom.conaffinity = ARM_COLLISION_BIT
        geom.margin = DETECTION_MARGIN
        geom.gap = DETECTION_MARGIN
    for body in child.bodies:
        body.gravcomp = 1.0
    frame = spec.worldbody.add_frame(pos=[float(v) for v in base],
                                     quat=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    spec.attach(child, frame=frame, prefix=prefix)
    finger_bodies = [b for b in spec.bodies if b.name.startswith(prefix) and "finger" in b.name]
    if len(finger_bodies) == 2:
        spec.add_exclude(bodyname1=finger_bodies[0].name, bodyname2=finger_bodies[1].name)
    spec.add_equality(name=GRASP_EQUALITY, type=mujoco.mjtEq.mjEQ_CONNECT, objtype=mujoco.mjtObj.mjOBJ_BODY,
                      name1=prefix + description.grasp_frame, name2="world", active=False)


class MujocoArm(Robot):
    """An arm of a MuJoCo scene, driven along joint paths; joint space is its arm joints.

    Args:
        host: the live scene.
        description: the arm's description.
        home: the home configuration (out of the camera's view).
        prefix: the prefix the arm was attached with.
        joint_speed: the fastest joint's speed along a path (rad/s).
        fingers: what counts as between the fingers.
        grasp_eq: id of the scene's ``connect`` equality that holds a caught body, or -1 (none).
        seed: seed of IK restarts.
        clearance: distance (m) an arm geom must keep from everything for a configuration to be valid for
            planning: a planner checks motions at a finite resolution, and the clearance keeps what
            happens between two checks from clipping an obstacle (:meth:`is_collision_free` is the
            strict test).
    """

    kind: Literal["floating_gripper", "arm"] = "arm"

    def __init__(self, host: ArmHost, description: ArmDescription, *, home: FloatArray, prefix: str = "arm/",
                 joint_speed: float = 1.0, fingers: FingerBox | None = None, grasp_eq: int = -1,
                 seed: int = 0, clearance: float = 0.01) -> None:
        if not 0.0 <= clearance <= DETECTION_MARGIN:
            raise ValueError(f"clearance must be within [0, {DETECTION_MARGIN}] m, got {clearance}")
        self.clearance = float(clearance)
        self._host = host
        self.description = description
        model = host.model
        self._kinematics = MujocoArmKinematics(model, description, prefix=prefix)
        self._qpos = self._kinematics.qpos
        self._dofs = self._kinematics.dofs
        obj = mujoco.mjtObj
        fingers_ids = [mujoco.mj_name2id(model, obj.mjOBJ_JOINT, prefix + name) for name in description.finger_joints]
        self._finger_qpos = np.array([model.jnt_qposadr[j] for j in fingers_ids if j >= 0], dtype=np.int64)
        self._finger_dofs = np.array([model.jnt_dofadr[j] for j in fingers_ids if j >= 0], dtype=np.int64)
        self._finger_value = description.finger_open
        self._command = np.array(host.data.qpos[self._qpos], dtype=float)
        self._velocity = np.zeros(len(self._qpos))
        self._grasp_body = self._kinematics.body
        arm_bodies = {b for b in range(model.nbody) if (mujoco.mj_id2name(model, obj.mjOBJ_BODY, b) or "")
                      .startswith(prefix)}
        self._arm_geom = np.array([int(model.geom_bodyid[g]) in arm_bodies for g in range(model.ngeom)], dtype=bool)
        self._check = mujoco.MjData(model)
        self.home = np.asarray(home, dtype=float)
        self.joint_speed = float(joint_speed)
        self.fingers = fingers or FingerBox()
        self.grasp_eq = int(grasp_eq)
        self.rng = np.random.default_rng(seed)
        self.attached: str | None = None
        self._attached_body: int | None = None

    # ------------------------------------------------------------------ kinematics
    @property
    def joint_limits(self) -> FloatArray:
        """``(dof, 2)`` joint bounds."""
        return self._kinematics.joint_limits

    @property
    def kinematics(self) -> KinematicModel:
        """FK and the grasp frame's Jacobian, on a private ``MjData``."""
        return self._kinematics

    def joint_positions(self) -> FloatArray:
        """The arm's current joint values."""
        return np.array(self._host.data.qpos[self._qpos], dtype=float)

    def forward_kinematics(self, q: FloatArray) -> Pose:
        """The grasp-frame pose at ``q``."""
        position, rotation = self._kinematics.forward(np.asarray(q, dtype=float))
        quaternion = np.zeros(4)
        mujoco.mju_mat2Quat(quaternion, rotation.reshape(-1))
        return Pose(position=position, quaternion=quaternion)

    def end_effector_pose(self) -> Pose:
        """The grasp frame's pose now."""
        return self.forward_kinematics(self.joint_positions())

    def inverse_kinematics(self, pose: Pose, *, seed: FloatArray | None = None) -> FloatArray | None:
        """A configuration within 0.1 mm and 1 mrad of ``pose``, or None (damped least squares, restarts)."""
        start = self.joint_positions() if seed is None else np.asarray(seed, dtype=float)
        solution = solve_ik(self._kinematics, pose, seed=start, rng=self.rng)
        return solution.q if solution.success else None

    # ------------------------------------------------------------------ collision checking
    def is_state_valid(self, q: FloatArray) -> bool:
        """Inside the limits, every arm geom ``clearance`` from everything else in the scene, no self-collision."""
        return self._clear_of(q, -self.clearance)

    def is_collision_free(self, q: FloatArray) -> bool:
        """Inside the limits and no arm geom penetrating anything (the strict test, no clearance)."""
        return self._clear_of(q, _PENETRATION)

    def _clear_of(self, q: FloatArray, depth: float) -> bool:
        """Inside the limits, no arm geom closer than ``-depth`` to anything else, none in another arm geom."""
        values = np.asarray(q, dtype=float)
        limits = self.joint_limits
        if values.shape != (self.dof,) or not np.all(np.isfinite(values)):
            return False
        if np.any(values < limits[:, 0] - _LIMIT_TOL) or np.any(values > limits[:, 1] + _LIMIT_TOL):
            return False
        model, check = self._host.model, self._check
        check.qpos[:] = self._host.data.qpos
        check.qpos[self._qpos] = values
        mujoco.mj_kinematics(model, check)
        mujoco.mj_collision(model, check)
        count = int(check.ncon)
        if count == 0:
            return True
        geoms = np.asarray(check.contact.geom[:count])
        dist = np.asarray(check.contact.dist[:count])
        arm = (geoms >= 0) & self._arm_geom[np.clip(geoms, 0, None)]
        touching = arm.any(axis=1)
        own = arm.all(axis=1)  # the arm's own links: near-touching by design, so only a penetration counts
        return not bool(np.any(touching & ~own & (dist < -depth)) or np.any(own & (dist < -_PENETRATION)))

    # ------------------------------------------------------------------ motion
    def place(self, q: FloatArray) -> None:
        """Put the arm at ``q`` at once, at rest, fingers open and holding nothing (a scene reset)."""
        self.open_gripper()
        self._set(np.asarray(q, dtype=float))

    def _set(self, q: FloatArray, velocity: FloatArray | None = None) -> None:
        """Command the arm to ``q`` (moving at ``velocity``) and put it there."""
        self._command = np.array(q, dtype=float)
        self._velocity = np.zeros(self.dof) if velocity is None else np.array(velocity, dtype=float)
        self.hold()

    def hold(self) -> None:
        """Put the arm and fingers where they are commanded (a host calls this before every physics step)."""
        data = self._host.data
        data.qpos[self._qpos] = self._command
        data.qvel[self._dofs] = self._velocity
        if self._finger_qpos.size:
            data.qpos[self._finger_qpos] = self._finger_value
            data.qvel[self._finger_dofs] = 0.0

    def execute_path(self, path: FloatArray) -> PrimitiveResult:
        """Follow ``path`` (``(K, dof)``), each segment at ``joint_speed`` for its fastest joint, stepping physics."""
        waypoints = np.asarray(path, dtype=float)
        if waypoints.ndim != 2 or waypoints.shape[1] != self.dof or len(waypoints) == 0:
            return PrimitiveResult(success=False, failure="bad_path",
                                   message=f"a path must be (K, {self.dof}) joint values, got {waypoints.shape}")
        host = self._host
        dt = float(host.model.opt.timestep)
        current = self.joint_positions()
        executed = [current]
        steps_done = 0
        for target in waypoints:
            delta = target - current
            steps = max(1, math.ceil(float(np.max(np.abs(delta))) / (self.joint_speed * dt) - 1e-9))
            velocity = delta / (steps * dt)
            for k in range(1, steps + 1):
                self._set(current + delta * (k / steps), velocity)
                host.step()
                steps_done += 1
            current = target
            executed.append(target)
            fault = host.fault()
            if fault is not None:
                return PrimitiveResult(success=False, failure="simulator_fault", message=fault,
                                       trajectory=np.asarray(executed), sim_time=steps_done * dt)
        self._set(current)
        return PrimitiveResult(success=True, trajectory=np.asarray(executed), sim_time=steps_done * dt)

    def move_to(self, pose: Pose, *, linear: bool = False) -> PrimitiveResult:
        """Move the grasp frame to ``pose``: along a Cartesian line when ``linear``, else a joint-space line."""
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
        if self._finger_qpos.size:
            self._host.data.qpos[self._finger_qpos] = value
            self._host.data.qvel[self._finger_dofs] = 0.0

    def close_gripper(self) -> GripperResult:
        """Close the fingers; attach the nearest graspable body only if it lies between them."""
        if self.attached is not None:
            return GripperResult(attached=self.attached, message="already holding it")
        positions, bodies, names = self._host.graspable()
        pose = self.end_effector_pose()
        rotation = quaternion_to_matrix(pose.quaternion)
        local = (np.asarray(positions, dtype=float) - pose.position) @ rotation
        box = self.fingers
        inside = ((np.abs(local[:, 1]) <= box.across) & (np.abs(local[:, 0]) <= box.width)
                  & (np.abs(local[:, 2]) <= box.length)) if len(local) else np.zeros(0, dtype=bool)
        self._set_fingers(0.0)
        if not inside.any():
            nearest = float(np.min(np.linalg.norm(local, axis=1))) if len(local) else math.inf
            return GripperResult(attached=None, message=f"void grasp: nothing between the fingers (nearest "
                                                        f"{nearest * 1000:.1f} mm from the grasp frame)")
        index = int(np.flatnonzero(inside)[np.argmin(np.linalg.norm(local[inside], axis=1))])
        if self.grasp_eq >= 0:
            model, data = self._host.model, self._host.data
            data.eq_active[self.grasp_eq] = 0
            model.eq_obj1id[self.grasp_eq] = self._grasp_body
            model.eq_obj2id[self.grasp_eq] = bodies[index]
            model.eq_data[self.grasp_eq, :6] = 0.0
            data.eq_active[self.grasp_eq] = 1
        self.attached = names[index]
        self._attached_body = bodies[index]
        return GripperResult(attached=names[index],
                             message=f"holding {names[index]} ({np.linalg.norm(local[index]) * 1000:.1f} mm from "
                                     "the grasp frame)")

    def open_gripper(self) -> None:
        """Open the fingers and let go."""
        if self.grasp_eq >= 0:
            self._host.data.eq_active[self.grasp_eq] = 0
        self._set_fingers(self.description.finger_open)
        self.attached = None
        self._attached_body = None
