"""``GroundTruthPerception``: the percept a perfect segmenter and path tracer would give."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from manipipe.core.interfaces.perception import Perception
from manipipe.core.types import Observation, Percept
from manipipe.plugins.tasks.rope_reshape.dlo.path import resample_path

from .config import GroundTruthConfig

__all__ = ["GroundTruthPerception"]


class GroundTruthPerception(Perception):
    """Mask = the observation's ground-truth rope mask; path = its rope vertices projected, in rope order.

    The path runs from the lexicographically smaller end (as the threshold perception orients it)
    and is resampled to ``n_keypoints`` points equally spaced along the projected rope. Without
    ground truth (a real camera, or a scene without the rope) the percept is not found, with the reason.
    """

    Config: ClassVar[type[GroundTruthConfig]] = GroundTruthConfig
    provides: ClassVar[frozenset[str]] = frozenset({"mask", "path"})
    config: GroundTruthConfig

    def _perceive(self, observation: Observation, *, rng: np.random.Generator) -> Percept:
        frame = observation.image()
        height, width = frame.rgb.shape[:2]
        size = (int(width), int(height))
        truth = observation.ground_truth
        if truth is None or truth.cable_mask is None or truth.cable_vertices is None:
            return Percept(found=False, reason="no ground truth in the observation (ground_truth perception needs "
                           "a simulator's rope mask and vertices)", image_size=size)
        mask = np.asarray(truth.cable_mask, dtype=bool)
        if mask.shape != (height, width):
            return Percept(found=False, reason=f"ground-truth mask {mask.shape} does not match the image "
                           f"{(height, width)}", image_size=size)
        vertices = np.asarray(truth.cable_vertices, dtype=np.float64)
        if not mask.any() or len(vertices) < 2:
            return Percept(found=False, reason="no rope in the ground truth", image_size=size)
        pixels = frame.camera.project(vertices)
        if tuple(pixels[0]) > tuple(pixels[-1]):
            pixels = pixels[::-1]
        path = resample_path(pixels, self.config.n_keypoints)
        return Percept(found=True, mask=mask, path=path, image_size=size,
                       features={"source": "ground_truth", "vertices": len(vertices)})
