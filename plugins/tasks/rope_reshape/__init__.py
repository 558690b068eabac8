"""The rope-reshaping application (the DLO paper): its representation, release rule, task and baselines.

Light registration module: it imports only the pydantic configs; the classes are resolved from
``"module:attribute"`` strings when built. Importing it also registers the Gymnasium environment
``manipipe/RopeReshape-v0`` (built lazily).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipipe.registry.hookspecs import hookimpl

from .config import (
    GridPathConfig,
    OracleConfig,
    PathOrderConfig,
    ProjectionReleaseConfig,
    RandomFreePointConfig,
    RopeReshapeConfig,
)

if TYPE_CHECKING:
    from manipipe.registry.components import ComponentRegistry

__all__ = ["ENV_ID", "manipipe_register", "register_gym_env"]

_PACKAGE = "manipipe.plugins.tasks.rope_reshape"
ENV_ID = "manipipe/RopeReshape-v0"
"""The Gymnasium id of the rope-reshaping pipeline (:class:`~.gym_env.RopeReshapeEnv`)."""


def register_gym_env() -> None:
    """Register :data:`ENV_ID` with Gymnasium (once)."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=f"{_PACKAGE}.gym_env:make_env")


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Add the rope application's components and its ``perception-data`` command."""
    registry.add_reproduction("dlo", module=f"{_PACKAGE}.reproduce",
                              help="the DLO reshaping paper: DQN and Q-learning x 3 seeds beside the baselines and "
                              "the paper's 76.7 and 86.7 percent")
    registry.add_command("perception-data", module=f"{_PACKAGE}.perception_data",
                         help="render self-labelled rope frames (masks, vertex paths, end points) for the learned "
                         "perception")
    registry.add(
        "representation", "grid_path",
        factory=f"{_PACKAGE}.representation:GridPathRepresentation", config=GridPathConfig,
        description="Spatial grid matrix + ordered key-point path; state s = 2 M_t + M* (Eq. 1)",
    )
    registry.add(
        "release", "projection",
        factory=f"{_PACKAGE}.release:PathProjectionRelease", config=ProjectionReleaseConfig,
        description="Release at the projection s = floor(k m / n + 1/2) onto the target path, angle by line fit",
    )
    registry.add(
        "task", "rope_reshape",
        factory=f"{_PACKAGE}.task:RopeReshapeTask", config=RopeReshapeConfig,
        description="Rope reshaping: target library, Eq. 3 reward (k = 10), success when rho > 0.9",
    )
    registry.add(
        "policy", "random_free_point",
        factory=f"{_PACKAGE}.baselines.random_free_point:RandomFreePointPolicy", config=RandomFreePointConfig,
        description="Baseline: a random rope cell not overlapped with the target (s == 2)",
    )
    registry.add(
        "policy", "path_order",
        factory=f"{_PACKAGE}.baselines.path_order:PathOrderPolicy", config=PathOrderConfig,
        description="Baseline: the first key point from end A whose cell is not overlapped",
    )
    registry.add(
        "policy", "oracle",
        factory=f"{_PACKAGE}.baselines.oracle:OraclePolicy", config=OracleConfig,
        description="Demonstrator: the rope point farthest from its projected target point (ground truth)",
    )


register_gym_env()
