"""``DloEndpointsPerception``: the rope's two end points by a CenterNet-style detector (the paper's YOLO's role)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from manipipe.core.interfaces.perception import Perception
from manipipe.core.testing.examples import ContractExamples
from manipipe.core.types import BoolArray, Observation, Percept

from .config import DloEndpointsConfig
from .detection import decode_peaks
from .inference import network_output, resolve_weights, to_frame
from .networks import endpoint_stride

__all__ = ["DloEndpointsPerception"]


class DloEndpointsPerception(Perception):
    """End-point candidates with scores; the percept is the two strongest, their boxes as the mask.

    The percept's path is the two end points ``(A, B)`` in raster order (a two-point path, as a
    detector gives no shape), its mask the union of their boxes, its features the scores.
    :meth:`detect` gives every candidate, for a walk that tries pairs of them (``ariadne``).
    Deterministic (``rng`` unused).
    """

    Config: ClassVar[type[DloEndpointsConfig]] = DloEndpointsConfig
    provides: ClassVar[frozenset[str]] = frozenset({"mask", "path"})
    config: DloEndpointsConfig

    @classmethod
    def contract_examples(cls, rng: np.random.Generator) -> ContractExamples:
        """The kit's inputs: a rope at the scale the network was trained for (:mod:`.contract_examples`)."""
        from .contract_examples import learned_contract_examples

        return learned_contract_examples(rng)

    def __init__(self, config: DloEndpointsConfig | Mapping[str, Any] | None = None) -> None:
        super().__init__(config)
        self.weights = resolve_weights(self.config.weights, "endpoints")

    def detect(self, rgb: np.ndarray) -> list[tuple[float, float, float]]:
        """Candidates ``(u, v, score)`` in frame pixels, strongest first."""
        import torch

        if self.config.threads:
            torch.set_num_threads(self.config.threads)
        output, matrix = network_output(self.weights, rgb, "endpoints")
        scale = float(np.sqrt(abs(np.linalg.det(matrix[:, :2]))))
        peaks = decode_peaks(torch.from_numpy(output), stride=endpoint_stride(self.weights.network),
                             threshold=self.config.threshold, top_k=self.config.top_k,
                             min_distance_px=self.config.min_distance_px * scale)
        if not peaks:
            return []
        points = to_frame(matrix, np.array([[u, v] for u, v, _ in peaks]))
        return [(float(p[0]), float(p[1]), score) for p, (_, _, score) in zip(points, peaks, strict=True)]

    def _perceive(self, observation: Observation, *, rng: np.random.Generator) -> Percept:
        rgb = np.ascontiguousarray(observation.image().rgb)
        height, width = rgb.shape[:2]
        size = (int(width), int(height))
        found = self.detect(rgb)
        if len(found) < 2:
            return Percept(found=False, reason=f"no rope found: {len(found)} end point(s) above the score threshold "
                           f"{self.config.threshold}, need 2", image_size=size)
        ends = sorted(found[:2], key=lambda p: (p[1], p[0]))
        path = np.array([[u, v] for u, v, _ in ends], dtype=np.float64)
        mask: BoolArray = np.zeros((height, width), dtype=bool)
        half = self.config.box_px
        for u, v, _ in ends:
            top, left = max(0, int(v - half)), max(0, int(u - half))
            mask[top:max(top, int(np.ceil(v + half))), left:max(left, int(np.ceil(u + half)))] = True
        features: dict[str, float | int | str] = {"candidates": len(found), "score_a": round(ends[0][2], 4),
                                                  "score_b": round(ends[1][2], 4)}
        return Percept(found=True, mask=mask, path=path, image_size=size, features=features)
