"""A robot arm in a MuJoCo scene: kinematics, collision checking, path execution, fingers.

The arm is attached to a scene's ``MjSpec`` by :func:`add_arm` (its links gravity-compensated, its
geoms colliding with the table, obstacles and itself but not with the rope). :class:`MujocoArm` is
the MuJoCo side of :class:`~manipipe.core.scenes.arm.ArmRobot`:

- kinematics on a private ``MjData`` (:class:`~.arm_model.MujocoArmKinematics`), so planning never
  disturbs the live scene;
- collision checking in another private ``MjData`` holding the scene's current state with the arm
  at ``q`` (``mj_collision``, with the arm geoms' margin raised to :data:`DETECTION_MARGIN` for the
  check only, so a clearance can be asked for; the arm's own links count only when they
  interpenetrate);
- the joints set every timestep (:meth:`MujocoArm.hold`, called by the host around each step);
- a caught rope vertex or object held by an inactive ``connect`` equality re-targeted to it.
"""

from __future__ import annotations

import itertools
import math
from typing import Any, Protocol

import numpy as np

from manipipe.core.scenes.arm import ArmRobot, FingerBox
from manipipe.core.scenes.robot_descriptions import ArmDescription
from manipipe.core.types import FloatArray

from .arm_model import MujocoArmKinematics, arm_spec
from .rendering import import_mujoco

__all__ = ["ARM_COLLISION_BIT", "GRASP_EQUALITY", "ArmHost", "FingerBox", "MujocoArm", "add_arm"]

mujoco = import_mujoco()

ARM_COLLISION_BIT = 2
"""The contype / conaffinity bit arm geoms collide through; the table and obstacles carry it in conaffinity."""

GRASP_EQUALITY = "arm_grasp"
"""Name of the inactive ``connect`` equality :func:`add_arm` adds; closing the fingers re-targets it."""

_PENETRATION = 1e-4
"""A contact deeper than this (m) is a collision."""
DETECTION_MARGIN = 0.03
"""In a collision check, arm geoms report contacts this far out (m), so clearances up to it can be checked
(the live physics never sees the margin: it is set only around the check)."""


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


def add_arm(spec: Any, description: ArmDescription, *, base: FloatArray, yaw: float = 0.0,
            prefix: str = "arm/") -> None:
    """Attach the arm to ``spec`` with its base at ``base`` turned by ``yaw`` about z.

    Its bodies are gravity-compensated (it is position-controlled), its geoms collide through
    :data:`ARM_COLLISION_BIT` only, the fingers' bodies (those named ``*finger*``) do not collide with
    each other, and an inactive ``connect`` equality named :data:`GRASP_EQUALITY` holds what the fingers
    catch.
    """
    child = arm_spec(description)
    for geom in child.geoms:
        geom.contype = ARM_COLLISION_BIT
        geom.conaffinity = ARM_COLLISION_BIT
    for body in child.bodies:
        body.gravcomp = 1.0
    frame = spec.worldbody.add_frame(pos=[float(v) for v in base],
                                     quat=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    spec.attach(child, frame=frame, prefix=prefix)
    finger_bodies = [b.name for b in spec.bodies if b.name.startswith(prefix) and "finger" in b.name]
    for first, second in itertools.combinations(finger_bodies, 2):
        spec.add_exclude(bodyname1=first, bodyname2=second)
    spec.add_equality(name=GRASP_EQUALITY, type=mujoco.mjtEq.mjEQ_CONNECT, objtype=mujoco.mjtObj.mjOBJ_BODY,
                      name1=prefix + description.grasp_frame, name2="world", active=False)


class MujocoArm(ArmRobot):
    """An arm of a MuJoCo scene (see :class:`~manipipe.core.scenes.arm.ArmRobot`).

    Args:
        host: the live scene.
        description: the arm's description.
        home: the home configuration (out of the camera's view).
        prefix: the prefix the arm was attached with.
        joint_speed: the fastest joint's speed along a path (rad/s).
        tool_speed: the tool frame's fastest speed along a path (m/s).
        fingers: what counts as between the fingers.
        grasp_eq: id of the scene's ``connect`` equality that holds a caught body, or -1 (none).
        seed: seed of IK restarts.
        clearance: metres an arm geom keeps from everything else in a valid configuration (at most
            :data:`DETECTION_MARGIN`).
    """

    def __init__(self, host: ArmHost, description: ArmDescription, *, home: FloatArray, prefix: str = "arm/",
                 joint_speed: float = 1.0, tool_speed: float = 0.25, fingers: FingerBox | None = None,
                 grasp_eq: int = -1, seed: int = 0, clearance: float = 0.01) -> None:
        if not 0.0 <= clearance <= DETECTION_MARGIN:
            raise ValueError(f"clearance must be within [0, {DETECTION_MARGIN}] m, got {clearance}")
        model = host.model
        kinematics = MujocoArmKinematics(model, description, prefix=prefix)
        super().__init__(description, kinematics, home=home, timestep=float(model.opt.timestep),
                         joint_speed=joint_speed, tool_speed=tool_speed, fingers=fingers, clearance=clearance,
                         seed=seed)
        self._host = host
        self._qpos, self._dofs = kinematics.qpos, kinematics.dofs
        obj = mujoco.mjtObj
        finger_ids = [mujoco.mj_name2id(model, obj.mjOBJ_JOINT, prefix + name) for name in description.finger_joints]
        self._finger_qpos = np.array([model.jnt_qposadr[j] for j in finger_ids if j >= 0], dtype=np.int64)
        self._finger_dofs = np.array([model.jnt_dofadr[j] for j in finger_ids if j >= 0], dtype=np.int64)
        self._held = np.array(host.data.qpos[self._qpos], dtype=float)
        self._velocity = np.zeros(len(self._qpos))
        self._grasp_body = kinematics.body
        arm_bodies = {b for b in range(model.nbody) if (mujoco.mj_id2name(model, obj.mjOBJ_BODY, b) or "")
                      .startswith(prefix)}
        self._arm_geom = np.array([int(model.geom_bodyid[g]) in arm_bodies for g in range(model.ngeom)], dtype=bool)
        self._arm_geom_ids = np.flatnonzero(self._arm_geom)
        self._check = mujoco.MjData(model)
        self.grasp_eq = int(grasp_eq)
        self._bodies: list[int] = []
        self._held_body = -1
        self._held_affinity: list[tuple[int, int]] = []

    # ------------------------------------------------------------------ hooks
    def _read_joints(self) -> FloatArray:
        return np.array(self._host.data.qpos[self._qpos], dtype=float)

    def _command(self, q: FloatArray, velocity: FloatArray, fingers: float) -> None:
        self._held = np.array(q, dtype=float)
        self._velocity = np.array(velocity, dtype=float)
        self._finger_value = float(fingers)
        self.hold()

    def hold(self) -> None:
        """Put the arm and fingers where they are commanded (the host calls this around every physics step)."""
        data = self._host.data
        data.qpos[self._qpos] = self._held
        data.qvel[self._dofs] = self._velocity
        if self._finger_qpos.size:
            data.qpos[self._finger_qpos] = self.description.finger_joint(self._finger_value)
            data.qvel[self._finger_dofs] = 0.0

    def _step(self) -> None:
        self._host.step()

    def _fault(self) -> str | None:
        return self._host.fault()

    def _clear(self, q: FloatArray, clearance: float) -> bool:
        """No arm geom within ``clearance`` of anything else but what it holds, none in another arm geom.

        Checked in a private ``MjData`` holding the scene's state with the arm at ``q``.
        """
        model, check = self._host.model, self._check
        check.qpos[:] = self._host.data.qpos
        check.qpos[self._qpos] = q
        mujoco.mj_kinematics(model, check)
        arm_geoms = self._arm_geom_ids
        margins = model.geom_margin[arm_geoms].copy()
        model.geom_margin[arm_geoms] = DETECTION_MARGIN  # contacts out to the margin, for this check only
        try:
            mujoco.mj_collision(model, check)
        finally:
            model.geom_margin[arm_geoms] = margins
        count = int(check.ncon)
        if count == 0:
            return True
        geoms = np.asarray(check.contact.geom[:count])
        dist = np.asarray(check.contact.dist[:count])
        arm = (geoms >= 0) & self._arm_geom[np.clip(geoms, 0, None)]
        touching = arm.any(axis=1)
        if self._held_body >= 0:  # what the fingers hold touches them
            touching &= ~(model.geom_bodyid[np.clip(geoms, 0, None)] == self._held_body).any(axis=1)
        own = arm.all(axis=1)  # the arm's own links: near-touching by design, so only a penetration counts
        limit = clearance if clearance > 0.0 else -_PENETRATION
        return not bool(np.any(touching & ~own & (dist < limit)) or np.any(own & (dist < -_PENETRATION)))

    def _graspable(self) -> tuple[FloatArray, list[str]]:
        positions, self._bodies, names = self._host.graspable()
        return positions, names

    def _attach(self, index: int, offset: FloatArray) -> None:
        if self.grasp_eq < 0:
            return
        model, data = self._host.model, self._host.data
        data.eq_active[self.grasp_eq] = 0
        model.eq_obj1id[self.grasp_eq] = self._grasp_body
        model.eq_obj2id[self.grasp_eq] = self._bodies[index]
        self._held_body = self._bodies[index]
        # The closed fingers hold it, they do not squeeze it away: no arm contact while it is held.
        held = np.flatnonzero(model.geom_bodyid == self._held_body)
        self._held_affinity = [(int(g), int(model.geom_conaffinity[g])) for g in held]
        for g, affinity in self._held_affinity:
            model.geom_conaffinity[g] = affinity & ~ARM_COLLISION_BIT
        model.eq_data[self.grasp_eq, :3] = offset  # held where it lies between the fingers: no snap
        model.eq_data[self.grasp_eq, 3:6] = 0.0
        data.eq_active[self.grasp_eq] = 1

    def _release(self) -> None:
        for g, affinity in self._held_affinity:
            self._host.model.geom_conaffinity[g] = affinity
        self._held_affinity = []
        self._held_body = -1
        if self.grasp_eq >= 0:
            self._host.data.eq_active[self.grasp_eq] = 0
