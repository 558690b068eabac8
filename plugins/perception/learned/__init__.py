"""The learned rope perception (issue 15): a cable-mask segmenter and an end-point detector in plain torch.

Components ``dlo_segmentation`` and ``dlo_endpoints``; by default both run the shipped
``weights/rope.ckpt`` (one :class:`~.networks.RopeNet`, one pass per image for both).

Trained from scratch on simulator renders that label themselves (:mod:`.dataset`, written by
``manipipe perception-data``), with the recipe that reproduces them (:mod:`.training`, run by
``manipipe perception-train``). This module imports nothing heavy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipipe.registry.hookspecs import hookimpl

from .config import DloEndpointsConfig, DloSegmentationConfig

if TYPE_CHECKING:
    from manipipe.registry.components import ComponentRegistry

__all__ = ["manipipe_register"]


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Register the ``dlo_segmentation`` and ``dlo_endpoints`` perceptions and the ``perception-train`` command."""
    registry.add(
        "perception",
        "dlo_segmentation",
        factory="manipipe.plugins.perception.learned.segmentation:DloSegmentationPerception",
        config=DloSegmentationConfig,
        requires=("torch", "cv2", "skimage"),
        description="a learned cable mask (RopeNet, trained on self-labelled renders) and its skeleton path",
    )
    registry.add(
        "perception",
        "dlo_endpoints",
        factory="manipipe.plugins.perception.learned.endpoints:DloEndpointsPerception",
        config=DloEndpointsConfig,
        requires=("torch",),
        description="the rope's two end points by a CenterNet-style detector (RopeNet's heatmap head)",
    )
    registry.add_command("perception-train", module="manipipe.plugins.perception.learned.cli",
                         help="train the rope segmenter or end-point detector from a recipe (checkpointed, resumable)")
