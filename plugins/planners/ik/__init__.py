"""The ``ik`` planner plugin: accurate damped-least-squares IK and Cartesian straight lines.

Light registration module: the planner class is resolved from a ``"module:attribute"`` string
when it is built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipipe.registry.hookspecs import hookimpl

from .config import IKPlannerConfig

if TYPE_CHECKING:
    from manipipe.registry.components import ComponentRegistry

__all__ = ["IKPlannerConfig", "manipipe_register"]


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Register the ``ik`` planner."""
    registry.add(
        "planner",
        "ik",
        factory="manipipe.plugins.planners.ik.planner:IKPlanner",
        config=IKPlannerConfig,
        description="Tolerance-driven damped-least-squares IK within the joint limits; Cartesian straight lines "
        "solved at waypoints with joint continuity; collision-checked",
    )
