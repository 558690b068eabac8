"""Parameters of the ``ground_truth`` perception (pydantic only)."""

from __future__ import annotations

from pydantic import Field

from manipipe.core.config import ComponentConfig

__all__ = ["GroundTruthConfig"]


class GroundTruthConfig(ComponentConfig):
    """How many key points the privileged percept's path has."""

    n_keypoints: int = Field(
        default=64, ge=2, le=1000,
        description="Key points of the path: the simulator's rope vertices projected by the camera and resampled "
        "uniformly along the rope (the same count as the threshold perception's default).",
    )
