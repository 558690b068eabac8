"""``DloSegmentationPerception``: the learned cable mask (a U-Net), and the rope's skeleton path on it."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import cv2
import numpy as np

from manipipe.core.interfaces.perception import Perception
from manipipe.core.testing.examples import ContractExamples
from manipipe.core.types import BoolArray, Observation, Percept
from manipipe.plugins.perception.threshold.segmenter import percept_from_mask

from .config import DloSegmentationConfig
from .guided_filter import guided_mask, working_scale
from .inference import network_output, opencv_matrix, resolve_weights

__all__ = ["DloSegmentationPerception"]


class DloSegmentationPerception(Perception):
    """Every cable-like pixel by a network trained on self-labelled renders; the largest piece is the rope.

    The image is fitted to the network's input (aspect kept), its probability mapped back to the
    frame by the fast guided filter under the frame's colour (``refine: guided``; ``none``: its logits
    bilinearly) and thresholded; then, as ``threshold`` does with its mask: connected pieces, the
    skeleton's longest trail, the ordered key points. Used under ``ariadne`` (``mask: learned``)
    every piece is kept and the walk picks the rope. Deterministic (``rng`` unused).
    """

    Config: ClassVar[type[DloSegmentationConfig]] = DloSegmentationConfig
    provides: ClassVar[frozenset[str]] = frozenset({"mask", "path"})
    config: DloSegmentationConfig

    @classmethod
    def contract_examples(cls, rng: np.random.Generator) -> ContractExamples:
        """The kit's inputs: a rope at the scale the network was trained for (:mod:`.contract_examples`)."""
        from .contract_examples import learned_contract_examples

        return learned_contract_examples(rng)

    def __init__(self, config: DloSegmentationConfig | Mapping[str, Any] | None = None) -> None:
        super().__init__(config)
        self.weights = resolve_weights(self.config.weights, "segmentation")

    def cable_mask(self, rgb: np.ndarray) -> BoolArray:
        """The mask of every cable-like pixel of ``rgb`` (before pieces are chosen)."""
        import torch

        if self.config.threads:
            torch.set_num_threads(self.config.threads)
        output, matrix = network_output(self.weights, rgb, "segmentation")
        height, width = rgb.shape[:2]
        if self.config.refine == "none":
            logits = cv2.warpAffine(output[0], opencv_matrix(matrix), (width, height),
                                    flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE)
            level = float(np.log(self.config.threshold / (1.0 - self.config.threshold)))
            return np.asarray(logits > level)
        # The probability at the frame's size divided by the integer scale nearest the network's, then the
        # guided filter under the frame's colour brings it to the frame's size.
        scale = working_scale((width, height), self.weights.input_size)
        coarse = (max(1, width // scale), max(1, height // scale))
        # coarse pixel centre (x, y) -> frame pixel centre ((x + 0.5) sx - 0.5, (y + 0.5) sy - 0.5) -> the input
        sx, sy = width / coarse[0], height / coarse[1]
        to_input = opencv_matrix(matrix) @ np.array([[sx, 0.0, (sx - 1) / 2.0], [0.0, sy, (sy - 1) / 2.0],
                                                     [0.0, 0.0, 1.0]])
        probability = 1.0 / (1.0 + np.exp(-output[0]))
        coarse_probability = cv2.warpAffine(probability.astype(np.float32), to_input, coarse,
                                            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                            borderMode=cv2.BORDER_REPLICATE)
        return guided_mask(rgb, coarse_probability, radius_px=self.config.refine_radius_px, eps=self.config.refine_eps,
                           level=self.config.threshold)

    def cable_pieces(self, rgb: np.ndarray, *, keep: str = "all") -> tuple[BoolArray, int]:
        """The mask's pieces of at least ``min_area_px`` (``keep``: ``all`` or the ``largest``) and their count."""
        mask = self.cable_mask(rgb)
        # BBDT (Grana et al.): the same labels and stats as OpenCV's default here, in a third of its time.
        n_labels, labels, stats, _ = cv2.connectedComponentsWithStatsWithAlgorithm(
            mask.astype(np.uint8), 8, cv2.CV_32S, cv2.CCL_BBDT)
        areas = stats[1:n_labels, cv2.CC_STAT_AREA]
        big = np.flatnonzero(areas >= self.config.min_area_px)
        if big.size == 0:
            return np.zeros(mask.shape, dtype=bool), 0
        kept = big[[int(np.argmax(areas[big]))]] if keep == "largest" else big
        wanted = np.zeros(n_labels, dtype=bool)  # a lookup per label: one gather, not a set test per pixel
        wanted[kept + 1] = True
        return wanted[labels], int(kept.size)

    def _perceive(self, observation: Observation, *, rng: np.random.Generator) -> Percept:
        rgb = np.ascontiguousarray(observation.image().rgb)
        height, width = rgb.shape[:2]
        chosen, pieces = self.cable_pieces(rgb, keep=self.config.keep)
        if pieces == 0:
            return Percept(found=False, reason=f"no rope found: no cable piece of at least min_area_px="
                           f"{self.config.min_area_px} px", image_size=(int(width), int(height)))
        return percept_from_mask(chosen, features={"area_px": int(chosen.sum()), "components": pieces},
                                 n_keypoints=self.config.n_keypoints)
