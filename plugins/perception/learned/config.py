"""Parameters of the learned rope perceptions (pydantic only: no torch import)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from manipipe.core.config import ComponentConfig

__all__ = ["DloEndpointsConfig", "DloSegmentationConfig"]

_WEIGHTS = ("The weights file (`manipipe perception-train` writes one); 'shipped': the package's own, trained on "
            "renders of both engines by the recipe beside them.")


class DloSegmentationConfig(ComponentConfig):
    """How :class:`~manipipe.plugins.perception.learned.segmentation.DloSegmentationPerception` segments cables."""

    weights: str = Field(default="shipped", description=_WEIGHTS)
    threshold: float = Field(default=0.5, gt=0.0, lt=1.0, description="Cable probability above which a pixel is cable.")
    keep: Literal["largest", "all"] = Field(default="largest",
                      description="largest: the largest connected piece of the mask is the rope; all: every cable.")
    min_area_px: int = Field(default=30, ge=1, description="Pieces of the mask smaller than this are dropped.")
    n_keypoints: int = Field(default=64, ge=2, le=1000, description="Key points of the skeleton path.")
    threads: int = Field(default=1, ge=0, le=256, description="torch threads for inference (0: torch's default).")


class DloEndpointsConfig(ComponentConfig):
    """How :class:`~manipipe.plugins.perception.learned.endpoints.DloEndpointsPerception` detects rope ends."""

    weights: str = Field(default="shipped", description=_WEIGHTS)
    threshold: float = Field(default=0.3, gt=0.0, lt=1.0, description="Detection score threshold.")
    top_k: int = Field(default=6, ge=2, le=100, description="At most this many candidates are kept.")
    min_distance_px: float = Field(default=8.0, ge=0.0, le=500.0,
                                   description="Non-maximum suppression: a weaker peak this close to a stronger "
                                   "one is dropped.")
    box_px: float = Field(default=12.0, gt=0.0, le=500.0, description="Half side of an end point's box in the mask.")
    threads: int = Field(default=1, ge=0, le=256, description="torch threads for inference (0: torch's default).")
