"""The ``rope_on_table`` scene: a rope on a table under an overhead camera, picked by a gripper.

One description for every backend (MuJoCo, PyBullet). Lengths are metres, angles degrees where
named ``*_deg``, colours RGB in [0, 1]. The world frame has z up; the table top is the plane
``z = table.height`` (z* in the paper); the camera looks straight down at it.

Default geometry (paper Sec. III: a 960x600 image of the table): the camera is 0.8 m above the
table with a 34.7 deg vertical field of view, so the image spans 0.80 m x 0.50 m of table and
one cell of the 10x16 grid is 5 cm x 5 cm (60 x 60 px). The 0.5 m rope, 12 mm thick, covers a
quarter of the width of every cell it crosses (above the default g_Th = 0.1) and, laid straight,
crosses 10 to 16 cells; the whole image is table, so everything the rope can reach is in view.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from ..camera import CameraModel
from ..config import ComponentConfig
from ..interfaces.simulator import SceneConfig

RGB = tuple[float, float, float]


class TableConfig(ComponentConfig):
    """The table: a box whose top is the plane z = ``height``."""

    height: float = Field(default=0.0, ge=-1.0, le=2.0, description="z* (m): height of the table top.")
    size_x: float = Field(default=1.2, gt=0.0, description="Table extent along x (m).")
    size_y: float = Field(default=0.9, gt=0.0, description="Table extent along y (m).")
    colour: RGB = Field(default=(0.92, 0.92, 0.9), description="Table colour (plain appearance).")
    friction: float = Field(default=1.0, gt=0.0, description="Sliding friction coefficient.")


class RopeConfig(ComponentConfig):
    """The rope: ``segments`` equal segments between ``segments + 1`` vertices."""

    segments: int = Field(default=35, ge=2, le=200, description="Number of segments (vertices - 1).")
    length: float = Field(default=0.5, gt=0.0, le=3.0, description="Rope length (m).")
    radius: float = Field(default=0.006, gt=0.0, le=0.05, description="Rope radius (m).")
    mass: float = Field(default=0.05, gt=0.0, description="Total rope mass (kg).")
    young: float = Field(default=1.0e4, gt=0.0, description="Young's modulus (Pa): bending stiffness.")
    poisson: float = Field(default=0.3, ge=0.0, lt=0.5, description="Poisson ratio.")
    damping: float = Field(default=0.001, ge=0.0, description="Internal damping.")
    friction: tuple[float, float, float] = Field(
        default=(1.0, 0.005, 0.0001), description="Sliding, torsional and rolling friction."
    )
    colour: RGB = Field(default=(0.08, 0.08, 0.1), description="Rope colour.")

    @property
    def segment_length(self) -> float:
        """Rest length of one segment (m)."""
        return self.length / self.segments


class CameraConfig(ComponentConfig):
    """The overhead camera: straight down at ``look_at`` from ``distance`` above the table."""

    width: int = Field(default=960, ge=8, le=4096, description="Image width (px).")
    height: int = Field(default=600, ge=8, le=4096, description="Image height (px).")
    fovy_deg: float = Field(default=34.7, gt=1.0, lt=170.0, description="Vertical field of view (deg).")
    distance: float = Field(default=0.8, gt=0.05, le=5.0, description="Height of the camera above the table (m).")
    look_at: tuple[float, float] = Field(default=(0.0, 0.0), description="Table point at the image centre (m).")

    def model(self, *, table_height: float) -> CameraModel:
        """The pinhole model: world +x to the right of the image, world +y to its top."""
        x, y = self.look_at
        return CameraModel.look_at(eye=(x, y, table_height + self.distance), target=(x, y, table_height),
                                   up=(0.0, 1.0, 0.0), width=self.width, height=self.height,
                                   fovy_deg=self.fovy_deg)

    def view_extent(self) -> tuple[float, float]:
        """Width and height (m) of the table area the image covers."""
        h = 2.0 * self.distance * math.tan(math.radians(self.fovy_deg) / 2.0)
        return h * self.width / self.height, h


class LightingConfig(ComponentConfig):
    """A headlight-free directional light from above (shadows off: they cost 3-4x per frame on a CPU)."""

    ambient: float = Field(default=0.45, ge=0.0, le=1.0)
    diffuse: float = Field(default=0.6, ge=0.0, le=1.0)
    specular: float = Field(default=0.05, ge=0.0, le=1.0)
    direction: tuple[float, float, float] = Field(default=(0.2, -0.3, -1.0))
    shadows: bool = Field(default=False, description="Cast shadows (slow on CPU renderers).")


class AppearanceConfig(ComponentConfig):
    """How the table looks.

    ``plain``, ``textured`` (a generated wood/noise texture) or ``cluttered`` (textured plus
    distractor objects of other colours and thin shapes). Seeded by the scene seed.
    """

    table: Literal["plain", "textured", "cluttered"] = Field(default="plain")
    texture_size: int = Field(default=256, ge=16, le=2048, description="Generated texture resolution (px).")
    distractors: int = Field(default=6, ge=0, le=50, description="Distractor objects when cluttered.")


class GripperConfig(ComponentConfig):
    """The floating gripper and its pick-and-drop motion (paper Sec. III)."""

    approach_height: float = Field(default=0.05, gt=0.0, le=0.5, description="z' (m): approach offset above z*.")
    reach: float = Field(default=0.015, gt=0.0, le=0.1,
                         description="A rope vertex within this distance (m) of the fingers is grasped.")
    speed: float = Field(default=0.25, gt=0.0, le=5.0, description="Cartesian speed (m/s).")
    grasp_height: float = Field(default=0.008, ge=0.0, le=0.05,
                                description="Height above z* of the fingers at the bottom of a descent (m).")


class ArmConfig(ComponentConfig):
    """A robot arm instead of the floating gripper (``robot: arm``), its base beside the camera's view."""

    name: Literal["panda"] = Field(default="panda", description="The arm's description (core/scenes/"
                                   "robot_descriptions.py): panda (Franka Emika Panda, pybullet_data, Apache-2.0).")
    base: tuple[float, float] | None = Field(
        default=None, description="Table-plane position of the base (m); None: beside the view's -y edge, "
        "0.1 m outside it, at the camera's x.")
    yaw: float | None = Field(default=None, description="Base rotation about z (rad); None: facing the view's centre.")
    home: tuple[float, ...] | None = Field(
        default=None, description="Joint values of the home pose, out of the camera's view; None: the arm's own "
        "folded pose (core/scenes/robot_descriptions.py), which with the default base is out of view.")
    joint_speed: float = Field(default=2.0, gt=0.0, le=10.0, description="Fastest joint's speed along a path (rad/s).")
    clearance: float = Field(default=0.01, ge=0.0, le=0.03,
                             description="Distance (m) the arm keeps from the table and obstacles when planning.")


class SettleConfig(ComponentConfig):
    """When the scene is still: every rope vertex slower than ``velocity`` for ``hold`` seconds."""

    velocity: float = Field(default=0.005, gt=0.0, description="Speed threshold (m/s).")
    hold: float = Field(default=0.1, ge=0.0, description="Seconds the rope must stay below it.")
    max_time: float = Field(default=2.0, gt=0.0, le=30.0, description="Give up settling after this (s).")


class HealthConfig(ComponentConfig):
    """Limits beyond which the simulation is considered broken (reset and reported)."""

    max_speed: float = Field(default=10.0, gt=0.0, description="Fastest plausible vertex speed (m/s).")
    max_stretch: float = Field(default=1.6, gt=1.0, description="Longest plausible segment / rest length.")
    max_distance: float = Field(default=2.0, gt=0.0, description="Farthest plausible vertex from the table centre (m).")


class RopeOnTableConfig(SceneConfig):
    """A rope lying on a table under an overhead camera, with a floating gripper."""

    kind: Literal["rope_on_table"] = "rope_on_table"
    table: TableConfig = Field(default_factory=TableConfig)
    rope: RopeConfig = Field(default_factory=RopeConfig)
    camera: CameraConfig = Field(default_factory=CameraConfig)
    lighting: LightingConfig = Field(default_factory=LightingConfig)
    appearance: AppearanceConfig = Field(default_factory=AppearanceConfig)
    gripper: GripperConfig = Field(default_factory=GripperConfig)
    robot: Literal["floating_gripper", "arm"] = Field(
        default="floating_gripper", description="floating_gripper: the fast default (a top-down gripper that moves "
        "itself); arm: the arm of the arm section, moved through the spec's planner.")
    arm: ArmConfig = Field(default_factory=ArmConfig)
    settle: SettleConfig = Field(default_factory=SettleConfig)
    health: HealthConfig = Field(default_factory=HealthConfig)
    initial: Literal["random", "library"] = Field(
        default="random", description="Initial shapes when a scenario gives none: seeded random or library shapes."
    )
    workspace_margin: float = Field(
        default=0.04, ge=0.0, description="Keep initial shapes this far inside the view (m)."
    )

    @model_validator(mode="after")
    def _rope_fits(self) -> RopeOnTableConfig:
        width, height = self.camera.view_extent()
        if self.rope.length > 2.0 * (width + height):
            raise ValueError(f"a {self.rope.length} m rope cannot lie inside a {width:.2f} x {height:.2f} m view")
        return self

    def arm_base(self) -> tuple[tuple[float, float, float], float]:
        """Where the arm's base stands (x, y, z at the table top) and its yaw (see :class:`ArmConfig`)."""
        x, y = self.camera.look_at
        _, height = self.camera.view_extent()
        base = self.arm.base if self.arm.base is not None else (x, y - 0.5 * height - 0.1)
        yaw = self.arm.yaw if self.arm.yaw is not None else math.atan2(y - base[1], x - base[0])
        return (float(base[0]), float(base[1]), float(self.table.height)), float(yaw)

    def camera_model(self) -> CameraModel:
        """The overhead camera's pinhole model."""
        return self.camera.model(table_height=self.table.height)

    def workspace(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the table area in view."""
        width, height = self.camera.view_extent()
        x, y = self.camera.look_at
        return x - width / 2, x + width / 2, y - height / 2, y + height / 2
