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

from manipipe.core.camera import CameraModel
from manipipe.core.config import ComponentConfig
from manipipe.core.interfaces.simulator import SceneConfig
from manipipe.core.scenes.description import (
    ArmConfig,
    CableConfig,
    CameraConfig,
    GripperConfig,
    HealthConfig,
    LightingConfig,
    SettleConfig,
    SurfaceConfig,
)

__all__ = ["AppearanceConfig", "RopeOnTableConfig"]


class AppearanceConfig(ComponentConfig):
    """How the table and the rope look.

    ``plain``, ``textured`` (a generated wood/noise texture), ``cluttered`` (textured plus
    distractor objects of other colours and thin shapes) or ``hard``: a photograph-like background
    of any colour (multi-scale noise, stripes, patches), a rope of any colour (a third of the scenes
    close to the table's own colour; ``patterned`` of them banded in two or three colours), other
    cables lying across it (some over it, hiding it, some
    under), the clutter, and a light of random direction and strength (highlights; shadows when
    ``lighting.shadows``). Everything is drawn from the scene seed, the same on every engine.
    """

    table: Literal["plain", "textured", "cluttered", "hard"] = Field(default="plain")
    texture_size: int = Field(default=256, ge=16, le=2048, description="Generated texture resolution (px).")
    distractors: int = Field(default=6, ge=0, le=50, description="Distractor objects when cluttered or hard.")
    cables: int = Field(default=3, ge=0, le=12, description="Other cables lying on the table when hard.")
    patterned: float = Field(default=1.0 / 3.0, ge=0.0, le=1.0,
                             description="When hard: the fraction of scenes whose rope is banded in 2-3 colours.")


class RopeOnTableConfig(SceneConfig):
    """A rope lying on a table under an overhead camera, with a floating gripper."""

    kind: Literal["rope_on_table"] = "rope_on_table"
    table: SurfaceConfig = Field(default_factory=SurfaceConfig)
    rope: CableConfig = Field(default_factory=CableConfig)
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
