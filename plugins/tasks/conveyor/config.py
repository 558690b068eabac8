"""Params of the conveyor application's components (pydantic only, imported at registration).

The paper (Sec. IV-V) gives no belt speeds, sizes or coordinates; the values here are this
project's choices, stated so that a reader can compare: belt speeds slow / medium / fast =
0.05 / 0.10 / 0.15 m/s; lanes 9 cm left / right of the centre line (left is +y, seen looking
downstream along +x); cuboid 4.5 x 4.5 x 5 cm, cylinder 5 cm across and 6 cm tall, sphere 5 cm
across, 500 kg/m^3.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from manipipe.core.config import ComponentConfig
from manipipe.core.interfaces.simulator import SceneConfig

__all__ = [
    "ALIGNMENTS",
    "SHAPES",
    "SPEEDS",
    "BinReleaseConfig",
    "ConveyorConfig",
    "ConveyorOracleConfig",
    "ConveyorSceneConfig",
    "PhaseTupleConfig",
    "ProximityConfig",
]

Shape = Literal["cuboid", "cylinder", "sphere"]
Speed = Literal["slow", "medium", "fast"]
Alignment = Literal["left", "center", "right"]

SHAPES: tuple[Shape, ...] = ("cuboid", "cylinder", "sphere")
"""The object classes, in the order of their class index."""
SPEEDS: tuple[Speed, ...] = ("slow", "medium", "fast")
"""The belt speed classes, in the order of their class index."""
ALIGNMENTS: tuple[Alignment, ...] = ("left", "center", "right")
"""The lateral alignments on the belt, in the order of their class index (left is +y)."""


def _speeds() -> dict[Speed, float]:
    return {"slow": 0.05, "medium": 0.10, "fast": 0.15}


def _heights() -> dict[Shape, float]:
    return {"cuboid": 0.05, "cylinder": 0.06, "sphere": 0.05}


class ConveyorSceneConfig(SceneConfig):
    """The conveyor cell: a belt with proximity sensors, the arm beside it, a bin (``task.params.scene``)."""

    kind: Literal["conveyor_cell"] = "conveyor_cell"
    belt_length: float = Field(default=1.4, gt=0.4, le=4.0, description="Belt length along x (m), centred on x = 0.")
    belt_width: float = Field(default=0.3, gt=0.1, le=1.0, description="Belt width along y (m).")
    belt_height: float = Field(default=0.1, ge=0.0, le=1.0, description="Height of the belt's top above the floor (m).")
    speeds: dict[Speed, float] = Field(
        default_factory=_speeds,
        description="Belt speed (m/s) of each speed class (the paper gives none: these are realistic choices).")
    lane_offset: float = Field(
        default=0.09, gt=0.0, le=0.4, description="Lateral offset (m) of the left / right lanes.")
    lane_jitter: float = Field(default=0.008, ge=0.0, le=0.05,
                               description="Uniform lateral jitter (m) of where an object enters its lane.")
    entry_x: float = Field(default=-0.55, description="Where objects are put on the belt (x, m; upstream).")
    gate_x: float = Field(default=-0.38, description="x of the first horizontal gate beam (m); the second is gate_gap "
                          "downstream.")
    gate_gap: float = Field(
        default=0.05, gt=0.005, le=0.3, description="Distance (m) between the two gate beams (speed).")
    gate_height: float = Field(
        default=0.012, gt=0.002, le=0.05, description="Height (m) of the gate beams above the belt.")
    array_x: float = Field(
        default=-0.28, description="x (m) of the row of downward-looking beams (position and shape).")
    array_beams: int = Field(default=31, ge=3, le=121, description="Downward beams across the belt, evenly spaced.")
    array_height: float = Field(default=0.25, gt=0.08, le=1.0, description="Height (m) of the downward beams' origins "
                                "above the belt.")
    sample_period: float = Field(default=0.004, gt=0.0, le=0.1, description="Seconds between sensor samples.")
    noise_std: float = Field(default=0.0, ge=0.0, le=0.05, description="Sensor noise (m, Gaussian, seeded).")
    dropout: float = Field(
        default=0.0, ge=0.0, lt=0.5, description="Probability that a sensor reading is lost (seeded).")
    pick_x: float = Field(default=0.0, description="x (m) of the row of pick coordinates (across the belt).")
    bin_position: tuple[float, float] = Field(
        default=(0.38, -0.38), description="Centre (x, y) of the bin on the floor (m).")
    bin_size: tuple[float, float, float] = Field(
        default=(0.2, 0.2, 0.08), description="Inner length, width, wall height "
                                                 "(m) of the bin.")
    arm: Literal["jaco", "panda"] = Field(
        default="jaco", description="The arm (core/scenes/robot_descriptions.py): jaco (the paper's Kinova JACO, its "
        "3-finger hand) or panda.")
    arm_base: tuple[float, float] = Field(default=(0.0, -0.55), description="Arm base position on the floor (m).")
    arm_yaw: float = Field(default=1.5708, description="Arm base rotation about z (rad): facing the belt.")
    ready_height: float = Field(default=0.3, gt=0.05, le=1.0, description="The arm waits (its home) with the tool this "
                                "high (m) over the pick row's centre.")
    joint_speed: float = Field(default=2.0, gt=0.0, le=10.0, description="The arm's fastest joint speed (rad/s).")
    tool_speed: float = Field(default=0.5, gt=0.0, le=3.0, description="The tool frame's fastest speed (m/s).")
    density: float = Field(default=500.0, gt=10.0, le=10000.0, description="Object density (kg/m^3).")
    cuboid: tuple[float, float, float] = Field(default=(0.045, 0.045, 0.05), description="Cuboid extents (m).")
    cylinder: tuple[float, float] = Field(default=(0.025, 0.06), description="Cylinder radius and height (m), upright.")
    sphere: float = Field(default=0.025, gt=0.01, le=0.05, description="Sphere radius (m).")
    camera_width: int = Field(default=160, ge=8, le=1920, description="Overhead camera width (px): figures only; the "
                              "agent sees no image.")
    camera_height: int = Field(default=100, ge=8, le=1200, description="Overhead camera height (px).")

    @model_validator(mode="after")
    def _layout(self) -> ConveyorSceneConfig:
        half = self.belt_length / 2
        if not -half < self.entry_x < self.gate_x < self.gate_x + self.gate_gap < self.array_x < self.pick_x < half:
            raise ValueError("along the belt the order must be: belt start < entry_x < gate_x < gate_x + gate_gap < "
                             "array_x < pick_x < belt end")
        if self.lane_offset + self.lane_jitter + 0.03 > self.belt_width / 2:
            raise ValueError("lane_offset + lane_jitter must leave 3 cm to the belt's edge")
        if set(self.speeds) != {"slow", "medium", "fast"} or any(v <= 0 or v > 1.0 for v in self.speeds.values()):
            raise ValueError("speeds: give slow, medium and fast, each in (0, 1] m/s")
        return self


class ConveyorConfig(ComponentConfig):
    """Params of the ``conveyor_pick_place`` task: its scene, conditions, MDP coordinates, reward."""

    scene: ConveyorSceneConfig = Field(default_factory=ConveyorSceneConfig, description="The conveyor cell.")
    shapes: list[Shape] = Field(default_factory=lambda: list(SHAPES), min_length=1,
                                description="Object classes of the goal set (each shape x speed x alignment).")
    speeds: list[Speed] = Field(default_factory=lambda: list(SPEEDS), min_length=1, description="Belt speeds.")
    alignments: list[Alignment] = Field(default_factory=lambda: list(ALIGNMENTS), min_length=1,
                                        description="Lateral alignments.")
    test_case: Literal[0, 1, 2, 3, 4, 5] = Field(
        default=0,
        description="Evaluation goals: 0 the goal set's conditions in turn; 1-5 the paper's random test cases "
        "(Table VII): 1 a third per alignment, 2 a third per speed, 3/4/5 at least 40 % cuboids / spheres / "
        "cylinders, random otherwise.")
    test_objects: int = Field(default=50, ge=1, le=10000, description="Objects per random test case (the paper's 50).")
    pre_pick_heights: list[float] = Field(
        default_factory=lambda: [0.07, 0.14, 0.21], min_length=1, max_length=5,
        description="Heights (m, above the belt) of the pre-pick rows; the rows stand over the three lanes.")
    grasp_yaws_deg: list[float] = Field(
        default_factory=lambda: [0.0, 45.0, 90.0], min_length=1, max_length=5,
        description="The grasp poses: gripper yaw (deg) from fingers closing across the belt.")
    grasp_height: float | None = Field(
        default=None, ge=0.0, le=0.1,
        description="Tool-frame height (m) above the belt at a pick; None: the arm's (jaco 0.04: its closed "
        "fingertips meet 2 cm below the tool frame; panda 0.025).")
    lift_height: float = Field(default=0.15, gt=0.0, le=0.5, description="How far (m) a grasped object is lifted.")
    place_height: float = Field(default=0.12, gt=0.0, le=0.5, description="Release height (m) above the bin's floor.")
    reward: Literal["paper", "negative_bonus"] = Field(
        default="paper",
        description="paper: 1 picked and placed, 0.5 grasped only, 0 otherwise; negative_bonus: -1 on a "
        "complete failure, +1 for choosing the hand-marked best coordinate (Sec. V-C).")
    planning_latency: float | Literal["measured"] = Field(
        default=0.1, description="Seconds of belt motion charged for each plan: a number (deterministic runs), or "
        "'measured' (the planner's wall time: the object moves while it plans; runs then differ).")
    max_wait: float = Field(default=30.0, gt=0.0, le=600.0, description="Seconds to wait for the sensors' signal.")
    settle_time: float = Field(default=0.8, gt=0.0, le=5.0, description="Seconds the released object is given to land.")


class ProximityConfig(ComponentConfig):
    """Params of the ``proximity`` perception (sensor time series -> speed, alignment, shape).

    The class prototypes describe the cell it is calibrated for (the defaults are the
    ``conveyor_pick_place`` task's default cell; the task refuses a perception calibrated for
    another cell).
    """

    min_samples: int = Field(default=3, ge=1, le=1000, description="Samples a beam must see the object in to count.")
    bridge: int = Field(default=4, ge=0, le=100, description="Lost readings bridged inside a run of a beam's hits.")
    belt_height: float = Field(default=0.1, ge=0.0, le=1.0, description="z (m) of the belt's surface.")
    speeds: dict[Speed, float] = Field(default_factory=_speeds,
                                       description="Belt speed (m/s) of each speed class: the nearest is chosen.")
    lane_offset: float = Field(
        default=0.09, gt=0.0, le=0.4, description="Lateral offset (m) of the left / right lanes.")
    heights: dict[Shape, float] = Field(default_factory=_heights,
                                        description="Height (m) of each object class standing on the belt.")
    flat_threshold: float = Field(default=0.7, gt=0.0, lt=1.0, description="A top flatter than this is a cuboid's or a "
                                  "cylinder's; a rounder one a sphere's.")


class PhaseTupleConfig(ComponentConfig):
    """Params of the ``phase_tuple`` representation (the paper's state tuple, discretised)."""

    pre_pick: int = Field(default=9, ge=1, le=64, description="Pre-pick coordinates (rows x heights of the task).")
    pick: int = Field(default=9, ge=1, le=64, description="Pick choices (pick coordinates x grasp poses of the task).")


class BinReleaseConfig(ComponentConfig):
    """Params of the ``bin`` release rule."""

    position: tuple[float, float, float] = Field(
        default=(0.38, -0.38, 0.17),
        description="Where the tool lets go (m): 12 cm over the floor of the default cell's bin, "
        "plus the 5 cm the tool frame sits above a held object's centre.")


class ConveyorOracleConfig(ComponentConfig):
    """The ``conveyor_oracle`` policy has no params."""
