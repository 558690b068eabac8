"""The conveyor application (the pick-and-place paper): proximity perception, the phased MDP, the task, the oracle.

Light registration module: it imports only the pydantic configs; the classes are resolved from
``"module:attribute"`` strings when built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipipe.registry.hookspecs import hookimpl

from .config import BinReleaseConfig, ConveyorConfig, ConveyorOracleConfig, PhaseTupleConfig, ProximityConfig

if TYPE_CHECKING:
    from manipipe.registry.components import ComponentRegistry

__all__ = ["manipipe_register"]

_PACKAGE = "manipipe.plugins.tasks.conveyor"


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Add the conveyor application's components and ``manipipe reproduce conveyor``."""
    registry.add_reproduction("conveyor", module=f"{_PACKAGE}.protocol",
                              help="the conveyor paper's Tables I-VII and Fig. 9-10 (Q-learning vs SARSA), ours "
                              "beside theirs, cell by cell")
    registry.add(
        "perception", "proximity",
        factory=f"{_PACKAGE}.perception:ProximityPerception", config=ProximityConfig,
        description="Proximity beams' time series -> object speed, lateral alignment and shape classes",
    )
    registry.add(
        "representation", "phase_tuple",
        factory=f"{_PACKAGE}.representation:PhaseTupleRepresentation", config=PhaseTupleConfig,
        description="The paper's state (phase, coordinate, grasp-pose set, speed, position, path), discretised",
    )
    registry.add(
        "release", "bin",
        factory=f"{_PACKAGE}.release:BinRelease", config=BinReleaseConfig,
        description="Release above the designated place position (the task's bin)",
    )
    registry.add(
        "task", "conveyor_pick_place",
        factory=f"{_PACKAGE}.task:ConveyorPickPlaceTask", config=ConveyorConfig,
        description="Pick moving objects off a belt sensed by proximity beams and place them in a bin",
    )
    registry.add(
        "policy", "conveyor_oracle",
        factory=f"{_PACKAGE}.oracle:ConveyorOraclePolicy", config=ConveyorOracleConfig,
        description="Upper bound: the hand-marked best coordinates of the true condition (ground truth)",
    )
