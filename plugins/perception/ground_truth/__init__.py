"""The ``ground_truth`` perception plugin: the simulator's rope mask and vertex order (privileged).

For ablations that separate decision making from perception errors: the percept is exact (the
segmentation render's mask, key points in the rope's true order even where it touches or crosses
itself), so a run with it measures the policy and the release rule alone. Real robots have no such
input; the paper's pipeline uses image segmentation (here ``threshold``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipipe.registry.hookspecs import hookimpl

from .config import GroundTruthConfig

if TYPE_CHECKING:
    from manipipe.registry.components import ComponentRegistry

__all__ = ["GroundTruthConfig", "manipipe_register"]


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Register the ``ground_truth`` perception component."""
    registry.add(
        "perception",
        "ground_truth",
        factory="manipipe.plugins.perception.ground_truth.perception:GroundTruthPerception",
        config=GroundTruthConfig,
        description="Privileged: the simulator's rope mask and its vertices projected in rope order (ablations)",
    )
