"""The conveyor cell as a backend-neutral scene: belt, proximity beams, objects built with trimesh, bin, arm.

Layout (world frame, metres; the floor is z = 0; the belt runs along +x; left is +y):

- the belt's top at ``belt_height``, ``belt_length`` x ``belt_width``, centred on the origin;
- two horizontal gate beams across the belt (from its right edge towards +y), ``gate_gap`` apart
  at ``gate_x``: the time between them gives the speed;
- a row of ``array_beams`` downward beams across the belt at ``array_x``: which beams see the
  object gives its lateral position, the ranges over time its height profile (its shape);
- the three objects (cuboid, cylinder, sphere) are free bodies: a reset puts the scenario's object
  on the belt at ``entry_x`` in its lane with a random yaw, the others parked on the floor;
- the bin: a floor plate and four walls at ``bin_position``;
- the arm beside the belt at ``arm_base`` facing it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from manipipe.core.scenes.description import (
    ArmConfig,
    Belt,
    CameraConfig,
    GripperConfig,
    RaySensor,
    RigidObject,
    SceneDescription,
    SensorSampling,
    SettleConfig,
    SurfaceConfig,
)
from manipipe.core.types import FloatArray, Scenario

from .config import ALIGNMENTS, SHAPES, ConveyorSceneConfig
from .goals import ConveyorGoal

__all__ = ["BELT", "ConveyorCell", "ObjectModel", "object_models"]

BELT = "belt"
"""The belt's name in the scene."""
GATE = ("gate_0", "gate_1")
"""The two horizontal gate beams, upstream first."""
_COLOURS = {"cuboid": (0.85, 0.35, 0.2, 1.0), "cylinder": (0.2, 0.55, 0.85, 1.0), "sphere": (0.3, 0.75, 0.3, 1.0)}


@dataclass(frozen=True)
class ObjectModel:
    """One object class as a mesh (from trimesh) with its mass properties."""

    shape: str
    vertices: FloatArray
    faces: np.ndarray
    mass: float
    height: float
    """Its height standing on the belt (m)."""
    inertia: FloatArray
    """Principal moments of inertia (kg m^2), as trimesh computes them for the mass."""


def object_models(config: ConveyorSceneConfig) -> dict[str, ObjectModel]:
    """The cuboid, cylinder and sphere as trimesh meshes centred on their centre of mass.

    Both engines get these vertices and faces and this mass (each computes the inertia of the
    same geometry; trimesh's is kept for reference).
    """
    import trimesh

    meshes = {
        "cuboid": trimesh.creation.box(extents=config.cuboid),
        "cylinder": trimesh.creation.cylinder(radius=config.cylinder[0], height=config.cylinder[1], sections=32),
        "sphere": trimesh.creation.icosphere(subdivisions=3, radius=config.sphere),
    }
    models = {}
    for shape, mesh in meshes.items():
        mesh.apply_translation(-mesh.center_mass)
        mesh.density = config.density
        models[shape] = ObjectModel(
            shape=shape, vertices=np.asarray(mesh.vertices, dtype=float), faces=np.asarray(mesh.faces, dtype=np.int64),
            mass=float(mesh.mass), height=float(mesh.extents[2]),
            inertia=np.asarray(mesh.principal_inertia_components, dtype=float))
    return models


class ConveyorCell:
    """The cell's geometry, shared by the scene, the task's controller and the oracle.

    Args:
        config: the scene params.
    """

    def __init__(self, config: ConveyorSceneConfig) -> None:
        self.config = config
        self._drawn: ConveyorGoal | None = None

    @property
    def belt_top(self) -> float:
        """Z of the belt's surface."""
        return float(self.config.belt_height)

    def lane_y(self, alignment: str) -> float:
        """The lateral position of a lane (left is +y)."""
        return {"left": 1.0, "center": 0.0, "right": -1.0}[alignment] * self.config.lane_offset

    @property
    def lanes(self) -> tuple[float, ...]:
        """The lanes' y, in :data:`ALIGNMENTS` order."""
        return tuple(self.lane_y(a) for a in ALIGNMENTS)

    @property
    def array_y(self) -> FloatArray:
        """Y of each downward beam, from the right edge (-y) to the left (+y)."""
        half = self.config.belt_width / 2 - 0.005
        return np.linspace(-half, half, self.config.array_beams)

    @cached_property
    def models(self) -> dict[str, ObjectModel]:
        """The object classes' meshes and masses."""
        return object_models(self.config)

    def parking(self, index: int) -> tuple[float, float, float]:
        """Where object ``index`` waits on the floor when it is not the scenario's (out of every beam)."""
        return (-0.9 + 0.15 * index, 0.6, 0.0)

    @property
    def bin_centre(self) -> FloatArray:
        """Centre of the bin's floor."""
        x, y = self.config.bin_position
        return np.array([x, y, 0.0])

    def in_bin(self, position: FloatArray) -> bool:
        """Whether a point lies inside the bin (within its walls, below their top)."""
        length, width, height = self.config.bin_size
        x, y = self.config.bin_position
        return bool(abs(position[0] - x) < length / 2 and abs(position[1] - y) < width / 2
                    and position[2] < height + 0.01)

    def sensors(self) -> tuple[RaySensor, ...]:
        """The gate beams and the downward array."""
        c, top = self.config, self.belt_top
        start = -(c.belt_width / 2 + 0.03)
        gate = tuple(RaySensor(name=GATE[i], origin=(c.gate_x + i * c.gate_gap, start, top + c.gate_height),
                               direction=(0.0, 1.0, 0.0), max_range=c.belt_width + 0.06) for i in range(2))
        array = tuple(RaySensor(name=f"array_{i:02d}", origin=(c.array_x, float(y), top + c.array_height),
                                direction=(0.0, 0.0, -1.0), max_range=c.array_height)
                      for i, y in enumerate(self.array_y))
        return gate + array

    def description(self) -> SceneDescription:
        """The scene every simulator compiles."""
        c, top = self.config, self.belt_top
        objects: list[RigidObject] = []
        for i, shape in enumerate(SHAPES):
            model = self.models[shape]
            x, y, _ = self.parking(i)
            objects.append(RigidObject(name=shape, kind="mesh", size=(), position=(x, y, model.height / 2 + 0.001),
                                       rgba=_COLOURS[shape], collides=True, mass=model.mass,
                                       vertices=model.vertices, faces=model.faces))
        objects.extend(self._bin())
        belt = Belt(name=BELT, size=(c.belt_length, c.belt_width), position=(0.0, 0.0, top),
                    velocity=(c.speeds["medium"], 0.0), thickness=max(0.02, min(top, 0.1)))
        return SceneDescription(
            name="conveyor_cell",
            surface=SurfaceConfig(height=0.0, size_x=2.6, size_y=2.0, colour=(0.75, 0.75, 0.72)),
            objects=tuple(objects), object_layout=self.object_layout, belt_layout=self.belt_layout,
            belts=(belt,), ray_sensors=self.sensors(),
            sensor_sampling=SensorSampling(period=c.sample_period, history=60.0, noise_std=c.noise_std,
                                           dropout=c.dropout),
            camera=CameraConfig(width=c.camera_width, height=c.camera_height, fovy_deg=50.0, distance=1.7,
                                look_at=(0.0, -0.15)),
            robot="arm",
            arm=ArmConfig(name=c.arm, base=c.arm_base, yaw=c.arm_yaw, joint_speed=c.joint_speed, clearance=0.005,
                          home_pose=(c.pick_x, 0.0, top + c.ready_height, 0.0)),
            gripper=GripperConfig(speed=c.tool_speed),
            settle=SettleConfig(velocity=1.0, hold=0.0, max_time=0.01),
        )

    def _bin(self) -> list[RigidObject]:
        length, width, height = self.config.bin_size
        x, y = self.config.bin_position
        wall, colour = 0.01, (0.45, 0.4, 0.35, 1.0)
        half_h = height / 2
        parts = [RigidObject(name="bin_floor", kind="box", size=(length / 2 + wall, width / 2 + wall, 0.005),
                             position=(x, y, 0.005), rgba=colour, collides=True)]
        for i, (dx, dy, hx, hy) in enumerate((
                (length / 2 + wall / 2, 0.0, wall / 2, width / 2 + wall), (-length / 2 - wall / 2, 0.0, wall / 2,
                                                                          width / 2 + wall),
                (0.0, width / 2 + wall / 2, length / 2, wall / 2), (0.0, -width / 2 - wall / 2, length / 2, wall / 2))):
            parts.append(RigidObject(name=f"bin_wall_{i}", kind="box", size=(hx, hy, half_h),
                                     position=(x + dx, y + dy, half_h), rgba=colour, collides=True))
        return parts

    def condition(self, rng: np.random.Generator, scenario: Scenario | None) -> ConveyorGoal:
        """The scenario's condition, or a random one (a reset without a scenario)."""
        if scenario is not None and isinstance(scenario.goal, ConveyorGoal):
            return scenario.goal
        shape, speed, alignment = (str(rng.choice(SHAPES)), str(rng.choice(("slow", "medium", "fast"))),
                                   str(rng.choice(ALIGNMENTS)))
        return ConveyorGoal(name=f"{shape}-{speed}-{alignment}", shape=shape, speed=speed, alignment=alignment)

    def object_layout(self, rng: np.random.Generator,
                      scenario: Scenario | None) -> Mapping[str, tuple[FloatArray, FloatArray]]:
        """The scenario's object on the belt at ``entry_x`` in its lane (jittered, random yaw), the others parked."""
        goal = self.condition(rng, scenario)
        self._drawn = goal
        c = self.config
        placed: dict[str, tuple[FloatArray, FloatArray]] = {}
        y = self.lane_y(goal.alignment) + float(rng.uniform(-c.lane_jitter, c.lane_jitter))
        yaw = float(rng.uniform(-math.pi, math.pi))
        for i, shape in enumerate(SHAPES):
            height = self.models[shape].height
            if shape == goal.shape:
                position = np.array([c.entry_x, y, self.belt_top + height / 2 + 0.001])
                quaternion = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
            else:
                px, py, _ = self.parking(i)
                position = np.array([px, py, height / 2 + 0.001])
                quaternion = np.array([1.0, 0.0, 0.0, 0.0])
            placed[shape] = (position, quaternion)
        return placed

    def belt_layout(self, rng: np.random.Generator, scenario: Scenario | None) -> Mapping[str, tuple[float, float]]:
        """The belt at the scenario's speed (a random condition's: the one the object layout drew for this reset)."""
        goal = self._drawn if scenario is None and self._drawn is not None else self.condition(rng, scenario)
        return {BELT: (float(self.config.speeds[goal.speed]), 0.0)}  # type: ignore[index]
