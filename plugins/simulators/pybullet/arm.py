"""A robot arm in a PyBullet scene: a kinematic twin for FK, Jacobians and collision checks; the live arm.

:class:`PybulletArmTwin` is a private DIRECT client holding the arm at the same base pose and
copies of the scene's static collision boxes (the table, obstacles): forward kinematics
(``getLinkState``), the tool frame's Jacobian (``calculateJacobian``) and collision queries
(``getClosestPoints``: a clearance from the boxes, no interpenetration of non-adjacent links) run
there, so planning never disturbs the live simulation. :class:`PybulletArm` is the PyBullet side of
:class:`~manipipe.core.scenes.arm.ArmRobot`: the live arm's joints are reset to the commanded
configuration around every Bullet step, it does not collide with the rope, a caught rope vertex is
held by a point-to-point constraint at the tool frame, and a caught free object (a rigid object
with a mass) by a fixed constraint where it lies, its contacts with the arm off while it is held.

An arm described in MJCF (the JACO) is loaded from the URDF generated from it
(:meth:`~manipipe.core.scenes.robot_descriptions.ArmDescription.urdf_path`).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from manipipe.core.kinematics import numerical_jacobian, quaternion_to_matrix
from manipipe.core.scenes.arm import ArmRobot, FingerBox
from manipipe.core.scenes.description import SceneDescription
from manipipe.core.scenes.robot_descriptions import ArmDescription
from manipipe.core.types import FloatArray

from .model import CableWorld, import_pybullet

__all__ = ["PybulletArm", "PybulletArmHost", "PybulletArmTwin", "load_arm"]

p = import_pybullet()

_PENETRATION = 1e-4


def _xyzw(yaw: float) -> list[float]:
    return [0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)]


def _rotation(xyzw: Sequence[float]) -> FloatArray:
    x, y, z, w = (float(v) for v in xyzw)
    return quaternion_to_matrix(np.array([w, x, y, z]))


def load_arm(description: ArmDescription, *, client: int, base: Sequence[float], yaw: float) -> int:
    """Load the arm's URDF into ``client`` with a fixed base at ``base`` turned by ``yaw``; its body id.

    Raises:
        InvalidInputError: the arm's files are missing (the message says how to get them).
    """
    return int(p.loadURDF(str(description.urdf_path()), basePosition=[float(v) for v in base],
                          baseOrientation=_xyzw(yaw), useFixedBase=True, physicsClientId=client))


class _Joints:
    """Joint and link indices of a loaded arm, by the description's names."""

    def __init__(self, body: int, client: int, description: ArmDescription) -> None:
        infos = [p.getJointInfo(body, j, physicsClientId=client) for j in range(p.getNumJoints(body,
                                                                                             physicsClientId=client))]
        by_name = {info[1].decode(): info for info in infos}
        missing = [n for n in (*description.arm_joints, *description.finger_joints) if n not in by_name]
        if missing:
            raise RuntimeError(f"the arm's URDF lacks joints {missing}")
        self.arm = [int(by_name[n][0]) for n in description.arm_joints]
        self.fingers = [int(by_name[n][0]) for n in description.finger_joints]
        links = {info[12].decode(): int(info[0]) for info in infos}
        if description.grasp_frame not in links:
            raise RuntimeError(f"the arm's URDF lacks the link {description.grasp_frame!r}")
        self.grasp_link = links[description.grasp_frame]
        self.movable = [int(info[0]) for info in infos if info[2] != p.JOINT_FIXED]
        self.limits = np.array([[float(by_name[n][8]), float(by_name[n][9])] for n in description.arm_joints])
        self.parents = {int(info[0]): int(info[16]) for info in infos}
        self.count = len(infos)


class PybulletArmTwin:
    """The arm and the scene's static boxes in a private client: FK, Jacobian and collision checks.

    Args:
        description: the arm's description.
        base: base position (m).
        yaw: base rotation about z (rad).
        boxes: ``(centre, half extents)`` of the static collision boxes (the table, obstacles).
    """

    def __init__(self, description: ArmDescription, *, base: Sequence[float], yaw: float,
                 boxes: Sequence[tuple[Sequence[float], Sequence[float]]]) -> None:
        self.description = description
        self.client = int(p.connect(p.DIRECT))
        try:
            self.body = load_arm(description, client=self.client, base=base, yaw=yaw)
        except BaseException:
            self.close()
            raise
        self.joints = _Joints(self.body, self.client, description)
        limits = self.joints.limits.copy()
        limits.setflags(write=False)
        self._limits = limits
        self._tool = quaternion_to_matrix(np.asarray(description.tool_quaternion, dtype=float))
        self.boxes = [int(p.createMultiBody(
            baseMass=0.0, basePosition=[float(v) for v in centre],
            baseCollisionShapeIndex=p.createCollisionShape(p.GEOM_BOX, halfExtents=[float(v) for v in half],
                                                           physicsClientId=self.client),
            physicsClientId=self.client)) for centre, half in boxes]
        self.pairs = self._self_collision_pairs()
        self._fingers = [0.0] * len(self.joints.fingers)

    def _self_collision_pairs(self) -> list[tuple[int, int]]:
        """Link pairs that may not interpenetrate.

        Not one rigid piece (links joined by fixed joints), not parent and child, not two fingers' pieces.
        """
        joints = self.joints
        group = {link: link for link in range(-1, joints.count)}

        def root(link: int) -> int:
            while group[link] != link:
                link = group[link]
            return link

        for link in range(joints.count):
            info = p.getJointInfo(self.body, link, physicsClientId=self.client)
            if info[2] == p.JOINT_FIXED:
                group[root(link)] = root(joints.parents[link])
        parent_group = {root(link): root(joints.parents[link]) for link in range(joints.count)
                        if root(link) != root(joints.parents[link])}
        fingers = {root(f) for f in joints.fingers}

        def apart(a: int, b: int) -> bool:
            ga, gb = root(a), root(b)
            return (ga != gb and parent_group.get(ga) != gb and parent_group.get(gb) != ga
                    and not (ga in fingers and gb in fingers))

        links = range(-1, joints.count)
        return [(a, b) for a in links for b in links if a < b and apart(a, b)]

    @property
    def joint_limits(self) -> FloatArray:
        """``(dof, 2)`` joint bounds from the URDF."""
        return self._limits

    def set_fingers(self, value: float) -> None:
        """Put the twin's fingers at opening ``value`` (they take part in collision checks)."""
        self._fingers = [self.description.finger_joint(value)] * len(self.joints.fingers)
        for joint, v in zip(self.joints.fingers, self._fingers, strict=True):
            p.resetJointState(self.body, joint, v, physicsClientId=self.client)

    def _place(self, q: FloatArray) -> None:
        for joint, value in zip(self.joints.arm, np.asarray(q, dtype=float).tolist(), strict=True):
            p.resetJointState(self.body, joint, value, physicsClientId=self.client)

    def forward(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Tool-frame position and rotation matrix at ``q``."""
        self._place(q)
        state = p.getLinkState(self.body, self.joints.grasp_link, computeForwardKinematics=True,
                               physicsClientId=self.client)
        return np.array(state[4], dtype=float), _rotation(state[5]) @ self._tool

    def jacobian(self, q: FloatArray) -> FloatArray:
        """``(6, dof)`` world-frame Jacobian of the tool frame's origin, by central differences of :meth:`forward`.

        (``calculateJacobian`` answers in the base frame about the link's centre of mass; differences of
        the forward kinematics are exact to 1e-9 here and need no frame bookkeeping.)
        """
        return numerical_jacobian(self.forward, q)

    def clear(self, q: FloatArray, clearance: float) -> bool:
        """No link within ``clearance`` of a box (0: penetrating it), no non-adjacent links interpenetrating."""
        self._place(q)
        client, body = self.client, self.body
        limit = clearance if clearance > 0.0 else -_PENETRATION
        for box in self.boxes:
            for point in p.getClosestPoints(body, box, distance=max(clearance, 0.0), physicsClientId=client):
                if int(point[3]) != -1 and float(point[8]) < limit:  # the base stands on the table
                    return False
        for a, b in self.pairs:
            for point in p.getClosestPoints(body, body, distance=0.0, linkIndexA=a, linkIndexB=b,
                                            physicsClientId=client):
                if float(point[8]) < -_PENETRATION:
                    return False
        return True

    def close(self) -> None:
        """Disconnect the twin's client."""
        with contextlib.suppress(p.error):  # already gone (interpreter shutdown)
            p.disconnect(physicsClientId=self.client)


class PybulletArmHost(Protocol):
    """The live PyBullet scene an arm lives in."""

    client: int
    config: SceneDescription
    world: CableWorld

    def step(self, count: int = 1) -> None:
        """Advance physics by ``count`` timesteps (holding the arm)."""
        ...

    def fault(self) -> str | None:
        """A simulator fault, or None."""
        ...

    def vertices(self) -> FloatArray:
        """``(N, 3)`` cable vertex positions."""
        ...

    @property
    def cable_name(self) -> str:
        """The cable's name (its vertex ``i`` is ``<name>_<i>``)."""
        ...


class PybulletArm(ArmRobot):
    """An arm of a PyBullet rope scene (see :class:`~manipipe.core.scenes.arm.ArmRobot`).

    Args:
        host: the live scene.
        description: the arm's description.
        body: the live arm's body id.
        twin: the kinematic twin.
        capsules: the rope's capsule body ids, in order.
        half_length: half a capsule's cylinder length (m).
        home: the home configuration.
        timestep: the scene's timestep (s).
        grasp_max_force: the grasp constraint's force limit (N).
        joint_speed, tool_speed, fingers, clearance, seed: see :class:`ArmRobot`.
    """

    def __init__(self, host: PybulletArmHost, description: ArmDescription, *, body: int, twin: PybulletArmTwin,
                 capsules: Sequence[int], half_length: float, home: FloatArray, timestep: float,
                 grasp_max_force: float, joint_speed: float = 1.0, tool_speed: float = 0.25,
                 fingers: FingerBox | None = None, clearance: float = 0.01, seed: int = 0) -> None:
        super().__init__(description, twin, home=home, timestep=timestep, joint_speed=joint_speed,
                         tool_speed=tool_speed, fingers=fingers, clearance=clearance, seed=seed)
        self._host = host
        self.body = int(body)
        self.twin = twin
        self.joints = _Joints(self.body, host.client, description)
        self._capsules = [int(c) for c in capsules]
        self._half_length = float(half_length)
        self._max_force = float(grasp_max_force)
        self._constraint: int | None = None
        self._held_object: int | None = None
        self._held = np.array(home, dtype=float)
        self._velocity = np.zeros(len(self.joints.arm))
        for link in range(-1, self.joints.count):  # the arm passes through the rope; only a grasp moves it
            for capsule in self._capsules:
                p.setCollisionFilterPair(self.body, capsule, link, -1, 0, physicsClientId=host.client)

    # ------------------------------------------------------------------ hooks
    def _read_joints(self) -> FloatArray:
        client = self._host.client
        return np.array([p.getJointState(self.body, j, physicsClientId=client)[0] for j in self.joints.arm])

    def _command(self, q: FloatArray, velocity: FloatArray, fingers: float) -> None:
        self._held = np.array(q, dtype=float)
        self._velocity = np.array(velocity, dtype=float)
        self._finger_value = float(fingers)
        self.twin.set_fingers(self._finger_value)
        self.hold()

    def hold(self) -> None:
        """Reset the live arm's joints to the commanded configuration (the host calls this around each step)."""
        client = self._host.client
        for joint, value, speed in zip(self.joints.arm, self._held.tolist(), self._velocity.tolist(), strict=True):
            p.resetJointState(self.body, joint, value, speed, physicsClientId=client)
        finger = self.description.finger_joint(self._finger_value)
        for joint in self.joints.fingers:
            p.resetJointState(self.body, joint, finger, 0.0, physicsClientId=client)

    def _step(self) -> None:
        self._host.step()

    def _fault(self) -> str | None:
        return self._host.fault()

    def _clear(self, q: FloatArray, clearance: float) -> bool:
        return self.twin.clear(q, clearance)

    def _free_objects(self) -> list[tuple[str, int]]:
        """Names and body ids of the scene's free objects (rigid objects with a mass)."""
        host = self._host
        return [(item.name, int(body)) for item, body in zip(host.config.objects, host.world.object_bodies,
                                                              strict=True) if item.mass > 0.0]

    def _graspable(self) -> tuple[FloatArray, list[str]]:
        """The cable's vertices, then the free objects' centres."""
        client = self._host.client
        vertices = np.asarray(self._host.vertices(), dtype=float).reshape(-1, 3)
        names = [f"{self._host.cable_name}_{i}" for i in range(len(vertices))]
        objects = self._free_objects()
        centres = [p.getBasePositionAndOrientation(body, physicsClientId=client)[0] for _, body in objects]
        return (np.vstack([vertices, np.asarray(centres, dtype=float).reshape(-1, 3)]),
                names + [name for name, _ in objects])

    def _attach(self, index: int, offset: FloatArray) -> None:
        client = self._host.client
        vertices = len(self._host.vertices())
        if index >= vertices:
            self._attach_object(self._free_objects()[index - vertices][1])
            return
        segment = min(index, len(self._capsules) - 1)
        pivot = [0.0, 0.0, -self._half_length if index < len(self._capsules) else self._half_length]
        # Held where it lies between the fingers (the grasp link has no inertial offset): no snap.
        constraint = p.createConstraint(self.body, self.joints.grasp_link, self._capsules[segment], -1,
                                        p.JOINT_POINT2POINT, [0.0, 0.0, 0.0], [float(v) for v in offset], pivot,
                                        physicsClientId=client)
        p.changeConstraint(constraint, maxForce=self._max_force, physicsClientId=client)
        self._constraint = int(constraint)

    def _attach_object(self, body: int) -> None:
        """Hold free object ``body`` where it is (a fixed constraint to the grasp link), off the arm's contacts."""
        client = self._host.client
        state = p.getLinkState(self.body, self.joints.grasp_link, computeForwardKinematics=True,
                               physicsClientId=client)
        link_position, link_orientation = state[0], state[1]  # the link's inertial frame: the constraint's frame
        position, orientation = p.getBasePositionAndOrientation(body, physicsClientId=client)
        inverse_position, inverse_orientation = p.invertTransform(link_position, link_orientation)
        local_position, local_orientation = p.multiplyTransforms(inverse_position, inverse_orientation, position,
                                                                 orientation)
        for link in range(-1, self.joints.count):  # the closed fingers hold it, they do not squeeze it away
            p.setCollisionFilterPair(self.body, body, link, -1, 0, physicsClientId=client)
        self._held_object = int(body)
        constraint = p.createConstraint(self.body, self.joints.grasp_link, body, -1, p.JOINT_FIXED, [0.0, 0.0, 0.0],
                                        list(local_position), [0.0, 0.0, 0.0],
                                        parentFrameOrientation=list(local_orientation),
                                        physicsClientId=client)
        p.changeConstraint(constraint, maxForce=self._max_force, physicsClientId=client)
        self._constraint = int(constraint)

    def _release(self) -> None:
        client = self._host.client
        constraint, self._constraint = self._constraint, None
        if constraint is not None:
            p.removeConstraint(constraint, physicsClientId=client)
        held, self._held_object = self._held_object, None
        if held is not None:
            for link in range(-1, self.joints.count):
                p.setCollisionFilterPair(self.body, held, link, -1, 1, physicsClientId=client)

    def close(self) -> None:
        """Close the twin's client."""
        self.twin.close()
