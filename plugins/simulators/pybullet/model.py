"""The PyBullet world of a scene description, built from its backend-neutral elements.

The rope is a chain of ``segments`` separate capsule bodies (capsule ``i`` spans rope vertices
``i`` and ``i + 1``, its axis the local z) joined end to end by ``JOINT_POINT2POINT`` constraints
(a multibody with spherical joints is exact but 7x slower; soft bodies jitter and can hang).
Capsules that overlap when the rope is straight never collide with each other.

A point-to-point chain is limp, and MuJoCo's 1D flex rope is a discrete elastic rod that bends
and twists, so the same rod is added as joint torques before every Bullet step
(:func:`bending_torques`), computed from the same ``young`` and ``poisson``:

* bending ``k = young * pi r^4 / 4 / l`` with the rod's tangent law (energy
  ``k/2 (2 tan(theta/2))^2``, stiffer than ``k theta`` in tight folds);
* twist ``k_t = G * pi r^4 / 2 / l``, ``G = young / (2 (1 + poisson))``, measured against each
  capsule's director parallel-transported from its neighbour (the rope is laid without twist).

Twist matters on a table: a rope dragged sideways rolls, and without twist stiffness the chain
stores none of that rolling and ends 4-5 cm from MuJoCo's rope after one pick-and-drop (measured;
with it, 7 mm). Capsule inertia is set to the exact solid capsule's (Bullet uses the bounding
box's), which makes a rope pushed sideways roll at MuJoCo's speed, and contacts drop cached points
beyond 0.2 mm (Bullet's 2 cm keeps stale points under a rolling capsule, which then speeds up).

The table is a static box whose visible top is a textured quad (texture row 0 at +y, column 0 at
-x, as MuJoCo maps it); rigid objects are static bodies (visual-only ones have no collision
shape). The floating gripper has no body: it is a point the grasp constraint pulls the held
vertex to, so it is never drawn. The texture pixels and the objects come with the scene
description, so a scene seed gives the same appearance as in the MuJoCo backend.
"""

from __future__ import annotations

import itertools
import math
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from manipipe.core.errors import ManipipeError
from manipipe.core.scenes.appearance import home_position
from manipipe.core.scenes.description import Belt, CableConfig, RigidObject, SceneDescription

from .config import PybulletConfig

__all__ = [
    "TABLE_THICKNESS",
    "CableWorld",
    "bending_stiffness",
    "bending_torques",
    "build_world",
    "capsule_inertia",
    "capsule_poses",
    "cross",
    "frames",
    "import_pybullet",
    "stable_substeps",
    "twist_stiffness",
]

TABLE_THICKNESS = 0.04

_MAX_HALF_BEND = math.radians(70.0)
"""Bends sharper than 140 degrees are resisted like 140 degrees (the tangent law's moment grows without bound)."""

_ROPE_GROUP = 2
_TABLE_GROUP = 1
_OBJECT_GROUP = 4
"""Free objects collide with the surface, the belts, each other and the cable."""


def import_pybullet() -> Any:
    """Import ``pybullet`` (its module has no type information), without its "pybullet build time" banner.

    The banner is printed by pybullet's C code at import: the import runs with the process's stdout
    and stderr pointed at the null device (and C's streams flushed there), so it never reaches a
    user's terminal, a log or a piped report.
    """
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    import ctypes

    sys.stdout.flush()
    sys.stderr.flush()
    saved = {fd: os.dup(fd) for fd in (1, 2)}
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in saved:
            os.dup2(null, fd)
        import pybullet

        ctypes.CDLL(None).fflush(None)
    finally:
        for fd, copy in saved.items():
            os.dup2(copy, fd)
            os.close(copy)
        os.close(null)
    return pybullet


p = import_pybullet()


@dataclass(frozen=True)
class CableWorld:
    """A built scene in one physics client and the ids its live scene needs.

    Attributes:
        client: the PyBullet physics client (DIRECT).
        table: body id of the table.
        capsules: ``(segments,)`` body ids of the cable's capsules, in order along it (none without a cable).
        joints: ids of the ``segments - 1`` point-to-point constraints between neighbouring capsules.
        half_length: half the cylinder length of a capsule (half a segment), m.
        stiffness: joint bending stiffness (N m / rad).
        twist_stiffness: joint twist stiffness (N m / rad).
        joint_damping: joint damping (N m s / rad), ``bending_damping`` capped for explicit stability.
        substeps: Bullet steps (each with fresh joint torques) per timestep.
        home: the gripper's home position, out of the camera's view.
        object_bodies: body ids of the rigid objects, in the description's order.
        belt_bodies: body ids of the belts, in the description's order.
        texture: PyBullet's id of the loaded surface texture, or None (plain surface).
    """

    client: int
    table: int
    capsules: NDArray[np.int64]
    joints: tuple[int, ...]
    half_length: float
    stiffness: float
    twist_stiffness: float
    joint_damping: float
    substeps: int
    home: NDArray[np.float64]
    object_bodies: tuple[int, ...]
    belt_bodies: tuple[int, ...]
    texture: int | None


def _cable(scene: SceneDescription) -> CableConfig:
    """The description's cable (this backend's scenes are built around one)."""
    if scene.cable is None:
        raise ManipipeError(f"scene {scene.name!r}: the PyBullet backend needs a cable in the scene description")
    return scene.cable


def bending_stiffness(settings: PybulletConfig, scene: SceneDescription) -> float:
    """Joint bending stiffness (N m / rad) of the discrete rod: ``bending_scale * young * pi r^4 / 4 / l``."""
    rope = _cable(scene)
    inertia = math.pi * rope.radius**4 / 4.0
    return float(settings.bending_scale * rope.young * inertia / rope.segment_length)


def twist_stiffness(settings: PybulletConfig, scene: SceneDescription) -> float:
    """Joint twist stiffness (N m / rad): ``twist_scale * G J / l``.

    ``G = young / (2 (1 + poisson))`` and ``J = pi r^4 / 2``; MuJoCo's rod derives the same ``G``.
    """
    rope = _cable(scene)
    shear = rope.young / (2.0 * (1.0 + rope.poisson))
    return float(settings.twist_scale * shear * math.pi * rope.radius**4 / 2.0 / rope.segment_length)


_STABLE_STIFFNESS = 0.45
"""Largest ``k dt^2 / I`` of the explicit joint torques kept stable (measured: 35 segments at 0.40 are, 50 at 0.83
are not)."""

_STABLE_DAMPING = 0.4
"""Largest ``c dt / I`` of the explicit joint damping (stability needs ``< 0.5``)."""


def stable_substeps(settings: PybulletConfig, scene: SceneDescription) -> int:
    """Bullet steps per timestep that keep the explicit bending and twist torques stable for this rope.

    Bending and twist stiffness grow and capsule inertia shrinks as segments get shorter: 35
    segments need one step per 1/240 s, 80 need three.
    """
    rope = _cable(scene)
    inertia = capsule_inertia(rope.mass / rope.segments, rope.radius, rope.segment_length)
    dt = settings.timestep
    ratio = max(bending_stiffness(settings, scene) * dt * dt / inertia[0],
                twist_stiffness(settings, scene) * dt * dt / inertia[2])
    return max(1, min(16, math.ceil(math.sqrt(ratio / _STABLE_STIFFNESS))))


def _xyzw(wxyz: tuple[float, float, float, float]) -> list[float]:
    w, x, y, z = wxyz
    return [x, y, z, w]


def _shape_args(part: RigidObject) -> tuple[int, dict[str, object]]:
    """PyBullet's geometry type and size arguments for a rigid object (MuJoCo's half-size conventions)."""
    if part.kind == "box":
        return p.GEOM_BOX, {"halfExtents": list(part.size)}
    if part.kind == "cylinder":
        return p.GEOM_CYLINDER, {"radius": part.size[0], "length": 2.0 * part.size[1]}
    if part.kind == "capsule":
        return p.GEOM_CAPSULE, {"radius": part.size[0], "length": 2.0 * part.size[1]}
    if part.kind == "sphere":
        return p.GEOM_SPHERE, {"radius": part.size[0]}
    if part.kind == "mesh":
        assert part.vertices is not None and part.faces is not None
        return p.GEOM_MESH, {"vertices": np.asarray(part.vertices, dtype=float).tolist(),
                             "indices": np.asarray(part.faces, dtype=int).ravel().tolist()}
    raise ManipipeError(f"unknown rigid object kind {part.kind!r} (box, cylinder, capsule, sphere)")


def _rigid_object(client: int, part: RigidObject) -> int:
    """A body for one rigid object: static (visual only without a collision shape) or, with a mass, free."""
    kind, size = _shape_args(part)
    visual = p.createVisualShape(kind, rgbaColor=list(part.rgba), physicsClientId=client, **size)
    collision = -1
    if part.collides:
        collision_size = dict(size)
        if "length" in collision_size:
            collision_size["height"] = collision_size.pop("length")
        collision = p.createCollisionShape(kind, physicsClientId=client, **collision_size)
    body = int(p.createMultiBody(baseMass=part.mass, baseCollisionShapeIndex=collision, baseVisualShapeIndex=visual,
                                 basePosition=list(part.position), baseOrientation=_xyzw(part.quaternion),
                                 physicsClientId=client))
    if part.mass > 0.0:
        p.setCollisionFilterGroupMask(body, -1, _OBJECT_GROUP, _TABLE_GROUP | _ROPE_GROUP | _OBJECT_GROUP,
                                      physicsClientId=client)
    return body


def _belt(client: int, belt: Belt) -> int:
    """A static slab whose top is the belt's surface (the scene moves what touches it, every step)."""
    half = [belt.size[0] / 2.0, belt.size[1] / 2.0, belt.thickness / 2.0]
    collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=list(belt.rgba), physicsClientId=client)
    body = int(p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=collision, baseVisualShapeIndex=visual,
                                 basePosition=[belt.position[0], belt.position[1],
                                               belt.position[2] - belt.thickness / 2.0], physicsClientId=client))
    p.setCollisionFilterGroupMask(body, -1, _TABLE_GROUP, _ROPE_GROUP | _OBJECT_GROUP, physicsClientId=client)
    return body


def _objects(client: int, scene: SceneDescription) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The bodies of the rigid objects (in the description's order) and of the belts."""
    return (tuple(_rigid_object(client, part) for part in scene.objects),
            tuple(_belt(client, belt) for belt in scene.belts))


def _free_mask(scene: SceneDescription) -> int:
    """The collision group the surface and the cable also collide with when there are free objects."""
    return _OBJECT_GROUP if any(part.mass > 0.0 for part in scene.objects) else 0


def _load_texture(client: int, texture: NDArray[np.uint8]) -> int:
    """Load an RGB uint8 image as a PyBullet texture (through a temporary PNG file)."""
    with tempfile.TemporaryDirectory(prefix="manipipe-pybullet-") as folder:
        path = Path(folder) / "table.png"
        if not cv2.imwrite(str(path), cv2.cvtColor(texture, cv2.COLOR_RGB2BGR)):
            raise ManipipeError(f"cannot write the table texture to {path}")
        tex = int(p.loadTexture(str(path), physicsClientId=client))
    if tex < 0:
        raise ManipipeError("PyBullet failed to load the table texture")
    return tex


def _table(client: int, scene: SceneDescription, texture: NDArray[np.uint8] | None) -> tuple[int, int | None]:
    """A static box (collision) whose visual is its top face: a quad with texture row 0 at +y, column 0 at -x."""
    table = scene.surface
    x, y = scene.camera.look_at
    hx, hy = table.size_x / 2.0, table.size_y / 2.0
    collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=[hx, hy, TABLE_THICKNESS / 2.0],
                                       physicsClientId=client)
    top = TABLE_THICKNESS / 2.0
    visual = p.createVisualShape(
        p.GEOM_MESH, vertices=[[-hx, -hy, top], [hx, -hy, top], [hx, hy, top], [-hx, hy, top]],
        indices=[0, 1, 2, 0, 2, 3], uvs=[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        normals=[[0.0, 0.0, 1.0]] * 4, rgbaColor=[*table.colour, 1.0], physicsClientId=client)
    body = int(p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=collision, baseVisualShapeIndex=visual,
                                 basePosition=[x, y, table.height - TABLE_THICKNESS / 2.0], physicsClientId=client))
    tex = None
    if texture is not None:
        tex = _load_texture(client, texture)
        p.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=[1.0, 1.0, 1.0, 1.0], physicsClientId=client)
    return body, tex


def _frictions(scene: SceneDescription) -> tuple[float, float]:
    """Per-body sliding friction of rope and table that reproduce MuJoCo's max-of-the-two contact friction.

    PyBullet multiplies the two bodies' coefficients: with ``sqrt(mu_rope)`` on every capsule and
    ``max(mu_rope, mu_table) / sqrt(mu_rope)`` on the table, rope-on-rope contacts get ``mu_rope``
    and rope-on-table contacts ``max(mu_rope, mu_table)``, as in MuJoCo.
    """
    rope, table = _cable(scene).friction[0], scene.surface.friction
    root = math.sqrt(rope)
    return root, max(rope, table) / root


def _world_without_cable(settings: PybulletConfig, scene: SceneDescription, *, client: int) -> CableWorld:
    """The surface (with its texture) and the objects, no cable: one Bullet step per timestep."""
    substeps = settings.substeps or 1
    p.setPhysicsEngineParameter(fixedTimeStep=settings.timestep / substeps,
                                numSolverIterations=settings.solver_iterations,
                                numSubSteps=0, deterministicOverlappingPairs=1,
                                contactBreakingThreshold=settings.contact_breaking_threshold, physicsClientId=client)
    p.setGravity(0.0, 0.0, -9.81, physicsClientId=client)
    table, tex = _table(client, scene, scene.texture)
    p.changeDynamics(table, -1, lateralFriction=scene.surface.friction, restitution=0.0, physicsClientId=client)
    p.setCollisionFilterGroupMask(table, -1, _TABLE_GROUP, _ROPE_GROUP | _OBJECT_GROUP, physicsClientId=client)
    bodies, belts = _objects(client, scene)
    return CableWorld(client=client, table=table, capsules=np.zeros(0, dtype=np.int64), joints=(), half_length=0.0,
                      stiffness=0.0, twist_stiffness=0.0, joint_damping=0.0, substeps=substeps,
                      home=home_position(scene), object_bodies=bodies, belt_bodies=belts, texture=tex)


def build_world(settings: PybulletConfig, scene: SceneDescription, *, client: int) -> CableWorld:
    """Create the surface (with its texture), the cable chain (laid straight along +x) and the objects in ``client``.

    A description without a cable gets the surface and the objects only.

    Raises:
        ManipipeError: When PyBullet fails to create a body or to load the texture.
    """
    p.resetSimulation(physicsClientId=client)
    if scene.cable is None:
        return _world_without_cable(settings, scene, client=client)
    rope = _cable(scene)
    substeps = settings.substeps or stable_substeps(settings, scene)
    p.setPhysicsEngineParameter(fixedTimeStep=settings.timestep / substeps,
                                numSolverIterations=settings.solver_iterations,
                                numSubSteps=0, deterministicOverlappingPairs=1,
                                contactBreakingThreshold=settings.contact_breaking_threshold, physicsClientId=client)
    p.setGravity(0.0, 0.0, -9.81, physicsClientId=client)
    table, tex = _table(client, scene, scene.texture)
    rope_mu, table_mu = _frictions(scene)
    p.changeDynamics(table, -1, lateralFriction=table_mu, restitution=0.0, physicsClientId=client)
    p.setCollisionFilterGroupMask(table, -1, _TABLE_GROUP, _ROPE_GROUP | _free_mask(scene), physicsClientId=client)
    length = rope.segment_length
    collision = p.createCollisionShape(p.GEOM_CAPSULE, radius=rope.radius, height=length, physicsClientId=client)
    colours = rope.segment_colours()
    visuals = {colour: p.createVisualShape(p.GEOM_CAPSULE, radius=rope.radius, length=length,
                                           rgbaColor=[*colour, 1.0], physicsClientId=client)
               for colour in dict.fromkeys(colours)}  # one visual shape per band colour
    x, y = scene.camera.look_at
    z = scene.surface.height + rope.radius + 0.002
    down_x = [0.0, math.sin(math.pi / 4.0), 0.0, math.cos(math.pi / 4.0)]  # local z along world +x
    capsules = []
    mass = rope.mass / rope.segments
    inertia = capsule_inertia(mass, rope.radius, length)
    mask = _TABLE_GROUP | (_ROPE_GROUP if settings.self_collision else 0) | _free_mask(scene)
    for i in range(rope.segments):
        body = p.createMultiBody(baseMass=mass, baseCollisionShapeIndex=collision,
                                 baseVisualShapeIndex=visuals[colours[i]],
                                 basePosition=[x + (i + 0.5) * length, y, z], baseOrientation=down_x,
                                 physicsClientId=client)
        if body < 0:
            raise ManipipeError("PyBullet failed to create a rope capsule")
        p.changeDynamics(body, -1, lateralFriction=rope_mu, spinningFriction=rope.friction[1],
                         rollingFriction=settings.rolling_friction, restitution=0.0,
                         linearDamping=settings.linear_damping, angularDamping=settings.angular_damping,
                         localInertiaDiagonal=inertia, physicsClientId=client)
        p.setCollisionFilterGroupMask(body, -1, _ROPE_GROUP, mask, physicsClientId=client)
        capsules.append(int(body))
    if list(capsules) != list(range(capsules[0], capsules[0] + len(capsules))):
        raise ManipipeError(f"rope capsule ids are not consecutive: {capsules}")
    # Capsules overlapping when the rope is straight never collide: neighbours, and the next-but-one
    # ones too when segments are shorter than the rope's diameter ((d - 1) l < 2.2 r).
    skip = 1 + math.floor(2.2 * rope.radius / length)
    for i in range(len(capsules)):
        for j in range(i + 1, min(i + skip + 1, len(capsules))):
            p.setCollisionFilterPair(capsules[i], capsules[j], -1, -1, 0, physicsClientId=client)
    joints = []
    for a, b in itertools.pairwise(capsules):
        joint = p.createConstraint(a, -1, b, -1, p.JOINT_POINT2POINT, [0.0, 0.0, 0.0], [0.0, 0.0, length / 2.0],
                                   [0.0, 0.0, -length / 2.0], physicsClientId=client)
        p.changeConstraint(joint, maxForce=settings.joint_max_force, physicsClientId=client)
        joints.append(int(joint))
    bodies, belts = _objects(client, scene)
    return CableWorld(client=client, table=table, capsules=np.array(capsules, dtype=np.int64), joints=tuple(joints),
                     half_length=length / 2.0, stiffness=bending_stiffness(settings, scene),
                     twist_stiffness=twist_stiffness(settings, scene),
                     joint_damping=min(settings.bending_damping,
                                       _STABLE_DAMPING * inertia[2] / (2.0 * settings.timestep / substeps)),
                     substeps=substeps,
                     home=home_position(scene), object_bodies=bodies, belt_bodies=belts, texture=tex)


def capsule_inertia(mass: float, radius: float, length: float) -> list[float]:
    """Principal moments ``(Ixx, Iyy, Izz)`` of a solid capsule (axis z, cylinder part ``length``) about its centre.

    Bullet's own capsule inertia is that of the bounding box, which makes a rolling rope 20 % too
    heavy to spin up (measured: a rope pushed sideways starts rolling at 0.56 instead of 0.66 of its
    speed); this is the exact one (cylinder plus two hemispheres of the same density).
    """
    r, h = radius, length
    cylinder, caps = math.pi * r * r * h, 4.0 / 3.0 * math.pi * r**3
    m_cyl, m_cap = mass * cylinder / (cylinder + caps), mass * caps / (cylinder + caps)
    axial = m_cyl * r * r / 2.0 + m_cap * 2.0 * r * r / 5.0
    transverse = (m_cyl * (r * r / 4.0 + h * h / 12.0)
                  + m_cap * (2.0 * r * r / 5.0 + h * h / 4.0 + 3.0 * h * r / 8.0))
    return [transverse, transverse, axial]


def _quat_between(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """The shortest rotation taking unit vector ``a`` to unit vector ``b``, as (x, y, z, w)."""
    cross = np.cross(a, b)
    w = 1.0 + float(np.dot(a, b))
    if w < 1e-9:  # opposite: a half turn about any axis perpendicular to a
        axis = np.cross(a, [1.0, 0.0, 0.0])
        if float(np.linalg.norm(axis)) < 1e-6:
            axis = np.cross(a, [0.0, 1.0, 0.0])
        axis = axis / float(np.linalg.norm(axis))
        return np.array([axis[0], axis[1], axis[2], 0.0])
    q = np.array([cross[0], cross[1], cross[2], w])
    return q / float(np.linalg.norm(q))


def _quat_mul(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Hamilton product of (x, y, z, w) quaternions."""
    x1, y1, z1, w1 = a
    x2, y2, z2, w2 = b
    return np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])


def capsule_poses(vertices: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Centres ``(S, 3)`` and orientations ``(S, 4)`` (x, y, z, w) of capsules spanning consecutive vertices.

    Each capsule's local z axis points from vertex ``i`` to vertex ``i + 1``. The first capsule
    turns by the shortest rotation from world +z; every next one is the previous one's frame
    parallel-transported onto its own axis (the shortest rotation between the two axes), so the
    chain is laid down without twist, as MuJoCo's rod starts untwisted.
    """
    a, b = vertices[:-1], vertices[1:]
    centres = 0.5 * (a + b)
    d = b - a
    d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    quats = np.empty((len(d), 4))
    quats[0] = _quat_between(np.array([0.0, 0.0, 1.0]), d[0])
    for i in range(1, len(d)):
        q = _quat_mul(_quat_between(d[i - 1], d[i]), quats[i - 1])
        quats[i] = q / float(np.linalg.norm(q))
    return centres, quats


def frames(quats: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World z axes (the capsules' axes) and x axes (their material directors) of (x, y, z, w) orientations."""
    x, y, z, w = quats[:, 0], quats[:, 1], quats[:, 2], quats[:, 3]
    axes = np.column_stack([2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)])
    directors = np.column_stack([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)])
    return axes, directors


def cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise cross products of ``(n, 3)`` arrays (several times faster than ``np.cross`` on small arrays)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _dot(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2])


def bending_torques(axes: NDArray[np.float64], directors: NDArray[np.float64], omega: NDArray[np.float64], *,
                    stiffness: float, twist_stiffness: float, damping: float,
                    tangent: bool = True) -> NDArray[np.float64]:
    """World torques ``(S, 3)`` on the capsules from the elastic, damped joints of a discrete rod.

    Joint ``j`` between capsules ``j`` and ``j + 1`` with unit axes ``a``, ``b``:

    * bending ``theta = atan2(|a x b|, a . b)`` pushes capsule ``j`` towards ``b`` and capsule
      ``j + 1`` towards ``a`` with ``stiffness * theta`` about ``a x b / |a x b|``;
    * twist ``psi``, the angle about ``b`` from capsule ``j``'s director parallel-transported onto
      ``b`` to capsule ``j + 1``'s director, is resisted with ``twist_stiffness * psi`` about the
      mean axis (equal and opposite on the two capsules);
    * their relative angular velocity is resisted with ``damping``.

    Args:
        axes: ``(S, 3)`` unit axes of the capsules, in order along the rope.
        directors: ``(S, 3)`` unit directors (local x axes) of the capsules.
        omega: ``(S, 3)`` their angular velocities.
        stiffness: bending stiffness (N m / rad).
        twist_stiffness: twist stiffness (N m / rad).
        damping: joint damping (N m s / rad).
        tangent: the rod's tangent bending law (else a linear spring).
    """
    a, b = axes[:-1], axes[1:]
    k = cross(a, b)
    sin = np.sqrt(_dot(k, k))
    cos = _dot(a, b)
    theta = np.arctan2(sin, cos)
    if tangent:
        half = np.minimum(0.5 * theta, _MAX_HALF_BEND)
        moment = 2.0 * stiffness * np.tan(half) / np.cos(half) ** 2
    else:
        moment = stiffness * theta
    scale = np.where(sin > 1e-12, moment / np.maximum(sin, 1e-12), stiffness)
    joint = scale[:, None] * k + damping * (omega[1:] - omega[:-1])
    if twist_stiffness > 0.0:
        d = directors[:-1]
        # Rodrigues with k = a x b: R d = d cos + k x d + k (k . d) / (1 + cos)
        carried = d * cos[:, None] + cross(k, d) + k * (_dot(k, d) / np.maximum(1.0 + cos, 1e-9))[:, None]
        e = directors[1:]
        psi = np.arctan2(_dot(cross(carried, e), b), _dot(carried, e))
        mean = a + b
        mean = mean / np.maximum(np.sqrt(_dot(mean, mean)), 1e-12)[:, None]
        joint = joint + (twist_stiffness * psi)[:, None] * mean
    torques = np.zeros_like(axes)
    torques[:-1] += joint
    torques[1:] -= joint
    return torques
