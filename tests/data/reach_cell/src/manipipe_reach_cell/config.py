"""Params of the reach-cell components (pydantic only: the registration module imports nothing else)."""

from __future__ import annotations

from pydantic import Field

from manipipe.core.config import ComponentConfig

__all__ = ["CellPairConfig", "GripperCellConfig", "ReachCellConfig", "StayReleaseConfig"]


class GripperCellConfig(ComponentConfig):
    """Params of :class:`~manipipe_reach_cell.perception.GripperCellPerception`."""

    extras_key: str = Field(default="gripper", min_length=1,
                            description="The ground truth's extras entry holding the gripper's (x, y, z, yaw).")


class CellPairConfig(ComponentConfig):
    """Params of :class:`~manipipe_reach_cell.representation.CellPairRepresentation`."""

    hover_height: float = Field(default=0.03, gt=0.0, le=0.5,
                                description="Height above the surface (m) at which the gripper stops over a cell.")
    offset_clip: int = Field(default=1, ge=1, le=10,
                             description="The state is the (row, col) offset from the gripper's cell to the "
                                         "target's, each clipped to [-offset_clip, offset_clip] (1: its signs).")


class StayReleaseConfig(ComponentConfig):
    """The ``stay`` release rule has no parameters: it releases where it grasped."""


class ReachCellConfig(ComponentConfig):
    """Params of :class:`~manipipe_reach_cell.task.ReachCellTask`."""

    rows: int = Field(default=4, ge=1, le=32, description="Grid rows over the camera's view (along y).")
    cols: int = Field(default=6, ge=1, le=32, description="Grid columns over the camera's view (along x).")
    targets: int = Field(default=8, ge=1, le=1024,
                         description="Target cells per goal set, distinct while there are cells enough.")
    max_steps: int = Field(default=12, ge=1, le=1000, description="Steps of an episode before it is truncated.")
    success_reward: float = Field(default=1.0, description="Reward of the step that reaches the target cell.")
    step_reward: float = Field(default=-0.1, description="Reward of every other step.")
    camera_width: int = Field(default=64, ge=8, le=4096, description="Overhead camera image width (px).")
    camera_height: int = Field(default=40, ge=8, le=4096, description="Overhead camera image height (px).")
