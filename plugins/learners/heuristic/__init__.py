"""The ``heuristic`` learner plugin: the paper's baselines and the oracle demonstrator.

Light registration module: it imports only the pydantic configs; the policy classes are resolved
from ``"module:attribute"`` strings when built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipipe.registry.hookspecs import hookimpl

from .config import OracleConfig, PathOrderConfig, RandomConfig, RandomFreePointConfig

if TYPE_CHECKING:
    from manipipe.registry.components import ComponentRegistry

__all__ = ["OracleConfig", "PathOrderConfig", "RandomConfig", "RandomFreePointConfig", "manipipe_register"]

_PACKAGE = "manipipe.plugins.learners.heuristic"


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Register the ``random``, ``random_free_point``, ``path_order`` and ``oracle`` policies."""
    registry.add(
        "policy",
        "random",
        factory=f"{_PACKAGE}.random_policy:RandomPolicy",
        config=RandomConfig,
        description="Baseline: a uniformly random grasp cell (void grasps included)",
    )
    registry.add(
        "policy",
        "random_free_point",
        factory=f"{_PACKAGE}.random_free_point:RandomFreePointPolicy",
        config=RandomFreePointConfig,
        description="Baseline: a random rope cell not overlapped with the target (s == 2)",
    )
    registry.add(
        "policy",
        "path_order",
        factory=f"{_PACKAGE}.path_order:PathOrderPolicy",
        config=PathOrderConfig,
        description="Baseline: the first key point from end A whose cell is not overlapped",
    )
    registry.add(
        "policy",
        "oracle",
        factory=f"{_PACKAGE}.oracle:OraclePolicy",
        config=OracleConfig,
        description="Demonstrator: the rope point farthest from its projected target point (ground truth)",
    )
