"""The reach-cell application: a floating gripper above a table reaches a target cell of a grid over it.

A third manipipe application written only against manipipe's public API, in a distribution of its
own. This registration module is light: it imports only the pydantic configs; the component
classes are named as ``"module:Class"`` strings and imported when built.
"""

from __future__ import annotations

from manipipe.registry import ComponentRegistry, hookimpl

from .config import CellPairConfig, GripperCellConfig, ReachCellConfig, StayReleaseConfig

__all__ = ["manipipe_register"]

_PACKAGE = "manipipe_reach_cell"


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Add the reach-cell perception, representation, release rule and task."""
    registry.add(
        "perception", "gripper_cell",
        factory=f"{_PACKAGE}.perception:GripperCellPerception", config=GripperCellConfig,
        description="The floating gripper's (x, y, z, yaw) from the ground truth, as proprioception",
    )
    registry.add(
        "representation", "cell_pair",
        factory=f"{_PACKAGE}.representation:CellPairRepresentation", config=CellPairConfig,
        description="Gripper cell and target cell as their clipped offset; actions: move up, down, left, right",
    )
    registry.add(
        "release", "stay",
        factory=f"{_PACKAGE}.release:StayRelease", config=StayReleaseConfig,
        description="Release where grasped (for tasks whose decision is one motion)",
    )
    registry.add(
        "task", "reach_cell",
        factory=f"{_PACKAGE}.task:ReachCellTask", config=ReachCellConfig,
        description="Move a floating gripper over a target cell of a grid over the table; reward 1 there, -0.1 else",
    )
