"""The learned mask's edge-aware upsampling: the fast guided filter under the frame's colour (real OpenCV, Numba)."""

from __future__ import annotations

import re

import cv2
import numpy as np
import pytest

from manipipe.plugins.perception.learned.guided_filter import guided_mask, working_scale

SCALE = 3


def _rope_frame(rng: np.random.Generator, size: tuple[int, int] = (240, 150)) -> tuple[np.ndarray, np.ndarray]:
    """A dark 7 px rope on a light, noisy, striped table at full size, and its mask."""
    width, height = size
    rgb = np.clip(rng.normal(190.0, 6.0, (height, width, 3)), 0, 255)
    rgb += 25.0 * (np.arange(width)[None, :, None] // 20 % 2)  # stripes: edges that are not the rope's
    t = np.linspace(0.0, 1.0, 60)
    path = np.column_stack([20 + t * (width - 40), height / 2 + 35 * np.sin(2.5 * t)])
    points = np.round(path * 4).astype(np.int32).reshape(-1, 1, 2)
    mask = np.zeros((height, width), np.uint8)
    cv2.polylines(mask, [points], False, 1, 7, cv2.LINE_8, shift=2)
    rgb[mask > 0] = (45.0, 35.0, 30.0)
    return np.clip(rgb, 0, 255).astype(np.uint8), mask > 0


def _coarse_probability(mask: np.ndarray) -> np.ndarray:
    """What a network at a third of the frame's size, taught 1 wherever a coarse pixel touches the rope, gives."""
    height, width = mask.shape
    touched = cv2.resize(mask.astype(np.float32), (width // SCALE, height // SCALE), interpolation=cv2.INTER_AREA) > 0
    coarse = touched.astype(np.float32)
    return np.asarray(cv2.GaussianBlur(coarse, (3, 3), 0.8), dtype=np.float32)


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def _reference(rgb: np.ndarray, probability: np.ndarray, radius_px: float, eps: float) -> np.ndarray:
    """The guided filter written out in float64 NumPy, applied at every pixel (no shortcut)."""
    height, width = rgb.shape[:2]
    coarse_h, coarse_w = probability.shape
    radius = max(1, round(radius_px / (width / coarse_w)))
    side = (2 * radius + 1, 2 * radius + 1)

    def mean(x: np.ndarray) -> np.ndarray:
        return cv2.blur(x, side, borderType=cv2.BORDER_REFLECT)

    guide = cv2.resize(rgb, (coarse_w, coarse_h), interpolation=cv2.INTER_AREA).astype(np.float64) / 255.0
    p = probability.astype(np.float64)
    mean_i, mean_p = mean(guide), mean(p)
    cov = mean(guide * p[..., None]) - mean_i * mean_p[..., None]
    sigma = np.empty((coarse_h, coarse_w, 3, 3))
    for i in range(3):
        for j in range(3):
            sigma[..., i, j] = mean(guide[..., i] * guide[..., j]) - mean_i[..., i] * mean_i[..., j]
    a = np.linalg.solve(sigma + eps * np.eye(3), cov[..., None])[..., 0]
    b = mean_p - (a * mean_i).sum(-1)
    a_full = cv2.resize(mean(a), (width, height), interpolation=cv2.INTER_LINEAR)
    b_full = cv2.resize(mean(b), (width, height), interpolation=cv2.INTER_LINEAR)
    return np.asarray((a_full * rgb / 255.0).sum(-1) + b_full)


def test_the_guided_mask_follows_the_frames_edges_where_the_coarse_mask_is_blocky() -> None:
    rgb, truth = _rope_frame(np.random.default_rng(3))
    probability = _coarse_probability(truth)
    height, width = truth.shape
    bilinear = cv2.resize(probability, (width, height), interpolation=cv2.INTER_LINEAR) > 0.5
    guided = guided_mask(rgb, probability, radius_px=8.0, eps=3e-4, level=0.5)
    assert guided.shape == truth.shape and guided.dtype == np.bool_
    assert _iou(guided, truth) > 0.95
    assert _iou(guided, truth) > _iou(bilinear, truth) + 0.05
    # the stripes' edges are not taken for the rope: nothing far from it is marked
    far = cv2.dilate(truth.astype(np.uint8), np.ones((9, 9), np.uint8)) == 0
    assert not guided[far].any()


@pytest.mark.parametrize("seed", [0, 1])
def test_the_compiled_shortcuts_give_the_full_computation(seed: int) -> None:
    rng = np.random.default_rng(seed)
    rgb, truth = _rope_frame(rng)
    rgb = np.clip(rgb.astype(np.int16) + rng.integers(-30, 30, rgb.shape), 0, 255).astype(np.uint8)
    probability = np.clip(_coarse_probability(truth) + rng.normal(0.0, 0.05, (50, 80)), 0, 1).astype(np.float32)
    reference = _reference(rgb, probability, 8.0, 3e-4) > 0.5
    guided = guided_mask(rgb, probability, radius_px=8.0, eps=3e-4, level=0.5)
    assert np.mean(guided != reference) < 1e-3  # float32 against float64: a tie at the level may flip


def test_a_frame_of_one_colour_keeps_the_coarse_mask() -> None:
    rgb = np.full((150, 240, 3), 128, np.uint8)
    square = np.zeros((150, 240), bool)
    square[45:105, 60:180] = True
    guided = guided_mask(rgb, _coarse_probability(square), radius_px=8.0, eps=3e-4, level=0.5)
    assert _iou(guided, square) > 0.9


def test_the_working_scale_is_the_integer_factor_to_the_networks_input() -> None:
    assert working_scale((960, 600), (320, 208)) == 3
    assert working_scale((320, 200), (320, 208)) == 1
    assert working_scale((100, 60), (320, 208)) == 1


def test_bad_refinement_params_are_one_clear_line(refused_params) -> None:
    assert re.search(r"refine.*guided.*none", refused_params("perception", "dlo_segmentation", {"refine": "sharpen"}))
    assert "refine_eps" in refused_params("perception", "dlo_segmentation", {"refine_eps": 0.0})
    under_ariadne = {"mask": "learned", "segmentation": {"refine": "sharpen"}}
    assert "refine" in refused_params("perception", "ariadne", under_ariadne)


def test_the_shipped_segmenter_marks_a_rope_more_exactly_with_the_guided_filter() -> None:
    from manipipe.core.testing.examples import example_camera
    from manipipe.core.types import CameraImage, Observation
    from manipipe.plugins.perception.learned.segmentation import DloSegmentationPerception

    rgb, truth = _rope_frame(np.random.default_rng(5), size=(960, 600))  # the renders' size: a third for the net
    observation = Observation(images={"cam": CameraImage(rgb=rgb, camera=example_camera(960, 600))})
    scores = {}
    for refine in ("guided", "none"):
        percept = DloSegmentationPerception({"refine": refine}).perceive(observation, rng=np.random.default_rng(0))
        assert percept.found and percept.mask is not None, percept.reason
        scores[refine] = _iou(percept.mask, truth)
    assert scores["guided"] > 0.9
    assert scores["guided"] > scores["none"] + 0.02
