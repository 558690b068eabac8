"""The ``heuristic`` learner plugin: task-independent baselines (``random``).

Light registration module: it imports only the pydantic configs; the policy classes are resolved
from ``"module:attribute"`` strings when built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipipe.registry.hookspecs import hookimpl

from .config import RandomConfig

if TYPE_CHECKING:
    from manipipe.registry.components import ComponentRegistry

__all__ = ["RandomConfig", "manipipe_register"]

_PACKAGE = "manipipe.plugins.learners.heuristic"


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Register the ``random`` policy."""
    registry.add(
        "policy",
        "random",
        factory=f"{_PACKAGE}.random_policy:RandomPolicy",
        config=RandomConfig,
        description="Baseline: a uniformly random grasp cell (void grasps included)",
    )
