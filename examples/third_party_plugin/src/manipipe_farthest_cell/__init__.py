"""Registration of the ``farthest_cell`` policy (light: the class is imported only when built)."""

from __future__ import annotations

from manipipe.registry import ComponentRegistry, hookimpl

from .config import FarthestCellConfig


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Add the ``farthest_cell`` grasp policy."""
    registry.add(
        "policy",
        "farthest_cell",
        factory="manipipe_farthest_cell.policy:FarthestCellPolicy",
        config=FarthestCellConfig,
        description="Grasp the off-target rope cell farthest from the target shape",
    )
