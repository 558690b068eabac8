"""The backend-neutral scene description: the elements a task's scene is made of, compiled by every engine.

A task describes its scene once (:meth:`~manipipe.core.interfaces.task.Task.scene_description`)
in these elements, and every simulator backend (MuJoCo, PyBullet) compiles them; a backend holds
no task logic. Lengths are metres, angles degrees where named ``*_deg``, colours RGB in [0, 1].
The world frame has z up; the work surface's top is the plane ``z = surface.height`` (z*); the
camera looks straight down at it.

Elements: a work surface (with an optional texture image), at most one cable (a deformable
linear object), rigid objects (boxes, cylinders, capsules, spheres, meshes; visual-only, static or
free bodies with a mass), moving belts, ray proximity sensors, an overhead camera, a
directional light, the robot (a floating gripper or an arm mount), and the scene's stillness and
health criteria. Where the cable lies, where the free objects stand and how fast the belts run
at a reset is the task's: the description's :attr:`SceneDescription.layout`,
:attr:`SceneDescription.object_layout` and :attr:`SceneDescription.belt_layout` are called by the
scene with the reset's seeded generator and scenario.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from ..camera import CameraModel
from ..config import ComponentConfig
from ..errors import InvalidInputError
from ..types import FloatArray, Scenario

__all__ = [
    "OBJECT_KINDS",
    "RGB",
    "ArmConfig",
    "Belt",
    "BeltLayout",
    "CableConfig",
    "CableLayout",
    "CameraConfig",
    "GripperConfig",
    "HealthConfig",
    "LightingConfig",
    "ObjectLayout",
    "RaySensor",
    "RigidObject",
    "SceneDescription",
    "SensorSampling",
    "SettleConfig",
    "SurfaceConfig",
]

RGB = tuple[float, float, float]


class SurfaceConfig(ComponentConfig):
    """The work surface (a table): a box whose top is the plane z = ``height``, centred under the camera."""

    height: float = Field(default=0.0, ge=-1.0, le=2.0, description="z* (m): height of the surface's top.")
    size_x: float = Field(default=1.2, gt=0.0, description="Surface extent along x (m).")
    size_y: float = Field(default=0.9, gt=0.0, description="Surface extent along y (m).")
    colour: RGB = Field(default=(0.92, 0.92, 0.9), description="Surface colour (plain appearance).")
    friction: float = Field(default=1.0, gt=0.0, description="Sliding friction coefficient.")


class CableConfig(ComponentConfig):
    """A deformable linear object (a cable): ``segments`` equal segments between ``segments + 1`` vertices."""

    segments: int = Field(default=35, ge=2, le=200, description="Number of segments (vertices - 1).")
    length: float = Field(default=0.5, gt=0.0, le=3.0, description="Cable length (m).")
    radius: float = Field(default=0.006, gt=0.0, le=0.05, description="Cable radius (m).")
    mass: float = Field(default=0.05, gt=0.0, description="Total cable mass (kg).")
    young: float = Field(default=1.0e4, gt=0.0, description="Young's modulus (Pa): bending stiffness.")
    poisson: float = Field(default=0.3, ge=0.0, lt=0.5, description="Poisson ratio.")
    damping: float = Field(default=0.001, ge=0.0, description="Internal damping.")
    friction: tuple[float, float, float] = Field(
        default=(1.0, 0.005, 0.0001), description="Sliding, torsional and rolling friction."
    )
    colour: RGB = Field(default=(0.08, 0.08, 0.1), description="Cable colour.")
    pattern: tuple[RGB, ...] = Field(
        default=(), max_length=4, description="A banded cable: the colours that follow ``colour`` along it, each "
        "band pattern_length long, in turn (empty: the cable has one colour).")
    pattern_length: float = Field(default=0.03, gt=0.0, le=1.0, description="Length of one colour band (m).")

    @property
    def segment_length(self) -> float:
        """Rest length of one segment (m)."""
        return self.length / self.segments

    def segment_colours(self) -> tuple[RGB, ...]:
        """Each segment's colour from the first vertex on: the band its middle lies in (colour, then pattern)."""
        bands = (self.colour, *self.pattern)
        middles = (np.arange(self.segments) + 0.5) * self.segment_length
        return tuple(bands[int(m // self.pattern_length) % len(bands)] for m in middles)


class CameraConfig(ComponentConfig):
    """An overhead camera: at ``distance`` above the surface, looking at ``look_at``, straight down or tilted.

    With ``tilt_deg`` the camera moves sideways (towards ``tilt_azimuth_deg``, counter-clockwise
    from world +x) at the same height until its optical axis makes that angle with the vertical,
    still through ``look_at``; image up stays as close to world +y as the tilt allows. The view
    extent and workspace stay those of the untilted camera (for the few degrees of jitter this is
    meant for, the image still covers them).
    """

    width: int = Field(default=960, ge=8, le=4096, description="Image width (px).")
    height: int = Field(default=600, ge=8, le=4096, description="Image height (px).")
    fovy_deg: float = Field(default=34.7, gt=1.0, lt=170.0, description="Vertical field of view (deg).")
    distance: float = Field(default=0.8, gt=0.05, le=5.0, description="Height of the camera above the surface (m).")
    look_at: tuple[float, float] = Field(default=(0.0, 0.0), description="Surface point at the image centre (m).")
    tilt_deg: float = Field(default=0.0, ge=0.0, le=30.0, description="Optical axis off the vertical (deg).")
    tilt_azimuth_deg: float = Field(default=0.0, ge=-360.0, le=360.0,
                                    description="Direction the camera moves to tilt (deg from world +x).")

    def eye(self, *, table_height: float) -> tuple[float, float, float]:
        """The camera centre in the world (m)."""
        x, y = self.look_at
        shift = self.distance * math.tan(math.radians(self.tilt_deg))
        azimuth = math.radians(self.tilt_azimuth_deg)
        return (x + shift * math.cos(azimuth), y + shift * math.sin(azimuth), table_height + self.distance)

    def model(self, *, table_height: float) -> CameraModel:
        """The pinhole model: world +x to the right of the image, world +y to its top (untilted)."""
        x, y = self.look_at
        return CameraModel.look_at(eye=self.eye(table_height=table_height), target=(x, y, table_height),
                                   up=(0.0, 1.0, 0.0), width=self.width, height=self.height,
                                   fovy_deg=self.fovy_deg)

    def view_extent(self) -> tuple[float, float]:
        """Width and height (m) of the surface area the image covers."""
        h = 2.0 * self.distance * math.tan(math.radians(self.fovy_deg) / 2.0)
        return h * self.width / self.height, h


class LightingConfig(ComponentConfig):
    """A headlight-free directional light from above (shadows off: they cost 3-4x per frame on a CPU)."""

    ambient: float = Field(default=0.45, ge=0.0, le=1.0)
    diffuse: float = Field(default=0.6, ge=0.0, le=1.0)
    specular: float = Field(default=0.05, ge=0.0, le=1.0)
    direction: tuple[float, float, float] = Field(default=(0.2, -0.3, -1.0))
    colour: RGB = Field(default=(1.0, 1.0, 1.0), description="Colour of the diffuse light (each channel in [0, 1]).")
    shadows: bool = Field(default=False, description="Cast shadows (slow on CPU renderers).")


class GripperConfig(ComponentConfig):
    """The floating gripper and its pick-and-drop motion (paper Sec. III)."""

    approach_height: float = Field(default=0.05, gt=0.0, le=0.5, description="z' (m): approach offset above z*.")
    reach: float = Field(default=0.015, gt=0.0, le=0.1,
                         description="A cable vertex within this distance (m) of the fingers is grasped.")
    speed: float = Field(default=0.25, gt=0.0, le=5.0, description="Cartesian speed (m/s).")
    grasp_height: float = Field(default=0.008, ge=0.0, le=0.05,
                                description="Height above z* of the fingers at the bottom of a descent (m).")


class ArmConfig(ComponentConfig):
    """A robot arm instead of the floating gripper (``robot: arm``), its base beside the camera's view."""

    name: Literal["panda", "jaco"] = Field(
        default="panda", description="The arm's description (core/scenes/robot_descriptions.py): panda (Franka "
        "Emika Panda, pybullet_data, Apache-2.0) or jaco (Kinova JACO, 6 DOF, 3-finger hand, dm-control 1.0.50's "
        "MJCF, Apache-2.0, fetched into a cache by `make venv`).")
    base: tuple[float, float] | None = Field(
        default=None, description="Table-plane position of the base (m); None: beside the view's -y edge, "
        "0.1 m outside it, at the camera's x.")
    yaw: float | None = Field(default=None, description="Base rotation about z (rad); None: facing the view's centre.")
    home: tuple[float, ...] | None = Field(
        default=None, description="Joint values of the home pose, out of the camera's view; None: the arm's own "
        "folded pose (core/scenes/robot_descriptions.py), which with the default base is out of view.")
    home_pose: tuple[float, float, float, float] | None = Field(
        default=None, description="The home as a top-down tool pose (x, y, z, yaw; m, rad), solved by IK from the "
        "folded home when the scene is built (a ready pose over a work area); takes the place of home.")
    joint_speed: float = Field(default=2.0, gt=0.0, le=10.0, description="Fastest joint's speed along a path (rad/s).")
    clearance: float = Field(default=0.01, ge=0.0, le=0.03,
                             description="Distance (m) the arm keeps from the table and obstacles when planning.")


class SettleConfig(ComponentConfig):
    """When the scene is still: every deformable vertex slower than ``velocity`` for ``hold`` seconds."""

    velocity: float = Field(default=0.005, gt=0.0, description="Speed threshold (m/s).")
    hold: float = Field(default=0.1, ge=0.0, description="Seconds every vertex must stay below it.")
    max_time: float = Field(default=2.0, gt=0.0, le=30.0, description="Give up settling after this (s).")


class HealthConfig(ComponentConfig):
    """Limits beyond which the simulation is considered broken (reset and reported)."""

    max_speed: float = Field(default=10.0, gt=0.0, description="Fastest plausible vertex speed (m/s).")
    max_stretch: float = Field(default=1.6, gt=1.0, description="Longest plausible segment / rest length.")
    max_distance: float = Field(default=2.0, gt=0.0,
                                description="Farthest plausible vertex from the surface centre (m).")


@dataclass(frozen=True)
class RigidObject:
    """A rigid object in the scene (MuJoCo's shape conventions; other backends convert).

    Attributes:
        name: unique within the scene.
        kind: ``box``, ``cylinder``, ``capsule``, ``sphere`` or ``mesh``.
        size: half-sizes: box ``(hx, hy, hz)``, cylinder ``(radius, half height)``, capsule ``(radius,
            half length of the cylinder part)``, sphere ``(radius,)``; the shape's axis is its local z
            (unused for a mesh).
        position: world position of the shape's centre (of the mesh's origin) where a reset puts it (m).
        quaternion: orientation ``(w, x, y, z)``.
        rgba: colour.
        collides: False for a visual-only object (clutter that nothing touches).
        mass: 0 for a static object; above 0 (kg) a free body that falls, rides a belt and can be
            pushed (its pose is in the observation's ground truth).
        vertices: a mesh's ``(V, 3)`` vertices in its own frame (m), e.g. from ``trimesh``.
        faces: a mesh's ``(F, 3)`` triangles (vertex indices).
        group: a name the object shares with others whose pixels the ground truth masks together
            (``GroundTruth.object_masks[group]``); empty: no mask.
    """

    name: str
    kind: str
    size: tuple[float, ...]
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.6, 0.6, 0.6, 1.0)
    collides: bool = False
    mass: float = 0.0
    vertices: FloatArray | None = field(default=None, compare=False)
    faces: NDArray[np.int64] | None = field(default=None, compare=False)
    group: str = ""

    def __post_init__(self) -> None:
        if self.kind not in OBJECT_KINDS:
            raise InvalidInputError(f"object {self.name!r}: kind {self.kind!r} is not one of {', '.join(OBJECT_KINDS)}")
        if self.kind == "mesh" and (self.vertices is None or self.faces is None):
            raise InvalidInputError(f"object {self.name!r}: a mesh needs its vertices and faces")
        if self.mass > 0.0 and not self.collides:
            raise InvalidInputError(f"object {self.name!r}: a free body (mass > 0) must collide")


OBJECT_KINDS = ("box", "cylinder", "capsule", "sphere", "mesh")
"""The shapes a :class:`RigidObject` may have."""


@dataclass(frozen=True)
class Belt:
    """A moving belt: a static slab whose top surface moves what lies on it at ``velocity``.

    Attributes:
        name: unique within the scene.
        size: ``(length along x, width along y)`` of the top surface (m).
        position: centre of the top surface (m).
        velocity: the surface's velocity ``(vx, vy)`` (m/s).
        thickness: of the slab (m).
        rgba: colour.
    """

    name: str
    size: tuple[float, float]
    position: tuple[float, float, float]
    velocity: tuple[float, float]
    thickness: float = 0.02
    rgba: tuple[float, float, float, float] = (0.15, 0.15, 0.15, 1.0)


@dataclass(frozen=True)
class RaySensor:
    """A ray proximity sensor (an infrared beam): the distance to the first thing on the ray, or -1.

    Attributes:
        name: unique within the scene; its reading is ``observation.sensors[name]``, shape ``(1,)``.
        origin: where the beam starts (m).
        direction: the beam's direction (normalised by the backends).
        max_range: nothing farther than this is seen (m).
    """

    name: str
    origin: tuple[float, float, float]
    direction: tuple[float, float, float]
    max_range: float = 1.0


class SensorSampling(ComponentConfig):
    """How a scene samples its ray sensors into time series (``Observation.sensor_history``)."""

    period: float = Field(default=0.004, gt=0.0, le=1.0,
                          description="Seconds between samples (at least one physics timestep).")
    history: float = Field(default=20.0, gt=0.0, le=600.0, description="Seconds of samples kept (the oldest go).")
    noise_std: float = Field(default=0.0, ge=0.0, le=0.1,
                             description="Standard deviation (m) of Gaussian noise on a reading that sees something.")
    dropout: float = Field(default=0.0, ge=0.0, lt=1.0,
                           description="Probability that a reading is lost (reads -1, as if nothing were seen).")


CableLayout = Callable[[np.random.Generator, Scenario | None], FloatArray]
"""Where a reset lays the cable: ``(N, 2)`` surface-plane vertex positions for the reset's generator and scenario."""

ObjectLayout = Callable[[np.random.Generator, Scenario | None], Mapping[str, tuple[FloatArray, FloatArray]]]
"""Where a reset puts free objects: name -> (position ``(3,)``, quaternion ``(w, x, y, z)``); others stay put."""

BeltLayout = Callable[[np.random.Generator, Scenario | None], Mapping[str, tuple[float, float]]]
"""The belt velocities a reset sets: name -> ``(vx, vy)`` (m/s); belts not named run at their own ``velocity``."""


@dataclass(frozen=True, kw_only=True)
class SceneDescription:
    """A whole scene in backend-neutral elements (what :meth:`Simulator.create_scene` compiles).

    Attributes:
        name: names the compiled model.
        surface: the work surface.
        texture: the surface's texture image ``(S, S, 3)`` uint8, or None for its plain colour.
        cable: the cable, or None.
        cable_name: its name; its vertex bodies are ``<cable_name>_<i>``.
        layout: where a reset lays the cable (the task's); required with a cable.
        objects: rigid objects (clutter, items; free bodies when their mass is above 0).
        object_layout: where a reset puts free objects (the task's; their description poses when None).
        belt_layout: the belt velocities a reset sets (the task's; each belt's own ``velocity`` when None).
        belts: moving belts.
        ray_sensors: ray proximity sensors (read into ``Observation.sensors``).
        sensor_sampling: sample the ray sensors into time series (``Observation.sensor_history``),
            with seeded noise and dropout; None: instantaneous readings only.
        camera: the overhead camera.
        lighting: the light.
        robot: ``floating_gripper`` (a top-down gripper that moves itself) or ``arm``.
        gripper: the floating gripper's motion (and the arm's tool speed and reach).
        arm: the arm and its mount (``robot: arm``).
        settle: when the scene counts as still.
        health: limits beyond which the simulation is broken.
    """

    name: str = "scene"
    surface: SurfaceConfig = field(default_factory=SurfaceConfig)
    texture: NDArray[np.uint8] | None = None
    cable: CableConfig | None = None
    cable_name: str = "cable"
    layout: CableLayout | None = None
    objects: tuple[RigidObject, ...] = ()
    object_layout: ObjectLayout | None = None
    belt_layout: BeltLayout | None = None
    belts: tuple[Belt, ...] = ()
    ray_sensors: tuple[RaySensor, ...] = ()
    sensor_sampling: SensorSampling | None = None
    camera: CameraConfig = field(default_factory=CameraConfig)
    lighting: LightingConfig = field(default_factory=LightingConfig)
    robot: Literal["floating_gripper", "arm"] = "floating_gripper"
    gripper: GripperConfig = field(default_factory=GripperConfig)
    arm: ArmConfig = field(default_factory=ArmConfig)
    settle: SettleConfig = field(default_factory=SettleConfig)
    health: HealthConfig = field(default_factory=HealthConfig)

    def object_groups(self) -> dict[str, tuple[int, ...]]:
        """The indices (into ``objects``) of each group's objects, for the ground truth's ``object_masks``."""
        groups: dict[str, list[int]] = {}
        for index, part in enumerate(self.objects):
            if part.group:
                groups.setdefault(part.group, []).append(index)
        return {group: tuple(indices) for group, indices in groups.items()}

    def belt_velocities(self, rng: np.random.Generator, scenario: Scenario | None) -> dict[str, tuple[float, float]]:
        """Every belt's velocity for a reset: the belt layout's where it names the belt, else the belt's own.

        Raises:
            InvalidInputError: the layout names a belt the scene does not have.
        """
        velocities = {belt.name: (float(belt.velocity[0]), float(belt.velocity[1])) for belt in self.belts}
        if self.belt_layout is not None:
            for name, velocity in self.belt_layout(rng, scenario).items():
                if name not in velocities:
                    raise InvalidInputError(f"scene {self.name!r}: the belt layout sets {name!r}, which is not a belt "
                                            f"(belts: {', '.join(velocities) or 'none'})")
                velocities[name] = (float(velocity[0]), float(velocity[1]))
        return velocities

    def arm_base(self) -> tuple[tuple[float, float, float], float]:
        """Where the arm's base stands (x, y, z at the surface top) and its yaw (see :class:`ArmConfig`)."""
        x, y = self.camera.look_at
        _, height = self.camera.view_extent()
        base = self.arm.base if self.arm.base is not None else (x, y - 0.5 * height - 0.1)
        yaw = self.arm.yaw if self.arm.yaw is not None else math.atan2(y - base[1], x - base[0])
        return (float(base[0]), float(base[1]), float(self.surface.height)), float(yaw)

    def camera_model(self) -> CameraModel:
        """The overhead camera's pinhole model."""
        return self.camera.model(table_height=self.surface.height)

    def workspace(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the surface area in view."""
        width, height = self.camera.view_extent()
        x, y = self.camera.look_at
        return x - width / 2, x + width / 2, y - height / 2, y + height / 2
