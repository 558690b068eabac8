"""The ``threshold`` perception plugin: OpenCV thresholding -> rope mask and ordered key points.

This module is the light registration module: it imports neither OpenCV nor scikit-image; the
component class is resolved from a ``"module:attribute"`` string only when it is built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipipe.registry.hookspecs import hookimpl

from .config import ThresholdConfig

if TYPE_CHECKING:
    from manipipe.registry.components import ComponentRegistry

__all__ = ["ThresholdConfig", "manipipe_register"]


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Register the ``threshold`` perception component."""
    registry.add(
        "perception",
        "threshold",
        factory="manipipe.plugins.perception.threshold.segmenter:ThresholdPerception",
        config=ThresholdConfig,
        requires=("cv2", "skimage"),
        description="OpenCV colour/Otsu thresholding + morphology -> rope mask and ordered key-point path",
        # the kit's example rope is 2 px thick on a 32x20 image: a 3 px opening would erase it
        contract_params={"open_kernel": 0, "min_area_px": 10},
    )
