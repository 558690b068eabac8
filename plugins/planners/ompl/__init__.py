"""The ``ompl`` planner plugin: OMPL 2 geometric planners in joint space.

Light registration module: it imports no OMPL; the planner class is resolved from a
``"module:attribute"`` string when it is built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipipe.registry.hookspecs import hookimpl

from .config import GEOMETRIC_PLANNERS, OMPLPlannerConfig

if TYPE_CHECKING:
    from manipipe.registry.components import ComponentRegistry

__all__ = ["GEOMETRIC_PLANNERS", "OMPLPlannerConfig", "manipipe_register"]


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Register the ``ompl`` planner."""
    registry.add(
        "planner",
        "ompl",
        factory="manipipe.plugins.planners.ompl.planner:OMPLPlanner",
        config=OMPLPlannerConfig,
        requires=("ompl",),
        extra="ompl",
        description="OMPL 2 geometric planning in joint space (RRTConnect by default; any planner by name), the "
        "scene's collision checker as validity checker",
    )
