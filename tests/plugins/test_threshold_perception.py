"""The ``threshold`` perception plugin on synthetic rope images drawn with OpenCV."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from manipipe.core.camera import CameraModel
from manipipe.core.errors import InputError, InvalidInputError
from manipipe.core.types import CameraImage, Observation, Percept
from manipipe.plugins.perception.threshold import ThresholdConfig, manipipe_register
from manipipe.plugins.perception.threshold.segmenter import ThresholdPerception
from manipipe.plugins.perception.threshold.skeleton import longest_skeleton_path

LIGHT, DARK = (225, 220, 210), (40, 35, 30)


def camera(width: int, height: int) -> CameraModel:
    return CameraModel(width=width, height=height, fx=100.0, fy=100.0, cx=width / 2, cy=height / 2,
                       world_from_camera=np.eye(4))


def observe(img: np.ndarray) -> Observation:
    return Observation(images={"top": CameraImage(rgb=img, camera=camera(img.shape[1], img.shape[0]))})


def perceive(img: np.ndarray, **params) -> Percept:
    return ThresholdPerception(params).perceive(observe(img), rng=np.random.default_rng(0))


def draw(
    points: Any,
    *,
    size: tuple[int, int] = (160, 100),
    thickness: int = 5,
    table: tuple[int, int, int] = LIGHT,
    rope: tuple[int, int, int] = DARK,
    noise: float = 0.0,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An RGB image with a polyline rope, the drawn mask and the drawn centre line in (u, v)."""
    width, height = size
    img = np.empty((height, width, 3), np.uint8)
    img[:] = table
    pts = np.asarray(points, np.int32).reshape(-1, 1, 2)
    cv2.polylines(img, [pts], isClosed=False, color=rope, thickness=thickness)
    drawn = np.zeros((height, width), np.uint8)
    cv2.polylines(drawn, [pts], isClosed=False, color=1, thickness=thickness)
    if noise:
        jitter = np.random.default_rng(seed).normal(0.0, noise, img.shape)
        img = np.clip(img + jitter, 0, 255).astype(np.uint8)
    centre = np.asarray(points, float) + 0.5  # pixel centres, as manipipe.core.camera defines them
    return img, drawn.astype(bool), centre


def path_of(percept: Percept) -> np.ndarray:
    assert percept.found and percept.path is not None, percept.reason
    return percept.path


def mask_of(percept: Percept) -> np.ndarray:
    assert percept.found and percept.mask is not None, percept.reason
    return percept.mask


def polyline_length(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def check_rope(percept: Percept, drawn: np.ndarray, centre: np.ndarray, *, n=64, end_tol=2.0, len_tol=0.05):
    assert percept.found, percept.reason
    height, width = drawn.shape
    assert percept.image_size == (width, height)
    assert percept.mask is not None and percept.mask.dtype == np.bool_ and percept.mask.shape == drawn.shape
    assert iou(percept.mask, drawn) > 0.8
    path = percept.path
    assert path is not None and path.dtype == np.float64 and path.shape == (n, 2)
    a, b = centre[0], centre[-1]
    ends = [path[0], path[-1]]
    direct = max(np.linalg.norm(ends[0] - a), np.linalg.norm(ends[1] - b))
    swapped = max(np.linalg.norm(ends[0] - b), np.linalg.norm(ends[1] - a))
    assert min(direct, swapped) < end_tol, (ends, a, b)
    true_length = polyline_length(centre)
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert steps.max() < 2.0 * true_length / (n - 1)  # ordered: consecutive key points are neighbours
    assert abs(polyline_length(path) - true_length) < len_tol * true_length
    # every key point lies on the rope
    cols = np.clip(path[:, 0].astype(int), 0, width - 1)
    rows = np.clip(path[:, 1].astype(int), 0, height - 1)
    assert percept.mask[rows, cols].all()


def s_curve() -> np.ndarray:
    t = np.linspace(0.0, 1.0, 40)
    return np.column_stack([20 + 120 * t, 50 + 28 * np.sin(2 * np.pi * t)]).round()


def u_curve() -> np.ndarray:
    t = np.linspace(0.0, np.pi, 40)
    return np.column_stack([80 - 50 * np.cos(t), 15 + 65 * np.sin(t)]).round()


# ----------------------------------------------------------------------------------------- registration


def test_registers_lazily() -> None:
    calls = []

    class Recorder:
        def add(self, kind, name, **kwargs):
            calls.append((kind, name, kwargs))

    manipipe_register(Recorder())  # type: ignore[arg-type]
    [(kind, name, kwargs)] = calls
    assert (kind, name) == ("perception", "threshold")
    assert kwargs["factory"] == "manipipe.plugins.perception.threshold.segmenter:ThresholdPerception"
    assert kwargs["config"] is ThresholdConfig
    assert tuple(kwargs["requires"]) == ("cv2", "skimage")
    ThresholdConfig.model_validate(kwargs["contract_params"])


# ----------------------------------------------------------------------------------------- shapes


def test_straight_rope_small_image() -> None:
    img, drawn, centre = draw([(4, 10), (27, 10)], size=(32, 20), thickness=3)
    percept = perceive(img, n_keypoints=16)
    check_rope(percept, drawn, centre, n=16, end_tol=2.0, len_tol=0.1)
    assert np.allclose(path_of(percept)[:, 1], 10.5, atol=0.6)


def test_diagonal_rope() -> None:
    img, drawn, centre = draw([(15, 80), (140, 25)], thickness=5)
    check_rope(perceive(img), drawn, centre)


def test_s_shape() -> None:
    img, drawn, centre = draw(s_curve(), thickness=5)
    check_rope(perceive(img), drawn, centre)


def test_u_shape_noisy() -> None:
    img, drawn, centre = draw(u_curve(), thickness=5, noise=12.0)
    check_rope(perceive(img, n_keypoints=40), drawn, centre, n=40)


def test_light_rope_on_dark_table() -> None:
    img, drawn, centre = draw(s_curve(), thickness=5, table=(30, 40, 35), rope=(235, 230, 220))
    check_rope(perceive(img, polarity="light"), drawn, centre)
    wrong = perceive(img)  # dark polarity picks the table: too big to be a rope
    assert not wrong.found and "max_area_fraction" in wrong.reason


def test_fixed_level() -> None:
    img, drawn, centre = draw(u_curve(), thickness=5)
    check_rope(perceive(img, method="fixed", fixed_level=128), drawn, centre)


def test_color_rope_on_textured_background_with_distractor() -> None:
    rng = np.random.default_rng(3)
    texture = rng.integers(90, 170, size=(100, 160, 1)) * np.array([1.0, 0.85, 0.65])  # brownish noise
    img = np.clip(cv2.GaussianBlur(texture, (5, 5), 0), 0, 255).astype(np.uint8)
    rope_pts = s_curve()
    cv2.polylines(img, [rope_pts.astype(np.int32).reshape(-1, 1, 2)], False, (200, 25, 30), 5)  # red rope
    cv2.circle(img, (130, 85), 9, (30, 60, 210), -1)  # blue distractor
    cv2.rectangle(img, (5, 5), (25, 20), (40, 40, 40), -1)  # dark distractor
    drawn = np.zeros((100, 160), np.uint8)
    cv2.polylines(drawn, [rope_pts.astype(np.int32).reshape(-1, 1, 2)], False, 1, 5)
    # a red range whose hue wraps around through 0, keeping every component that passes min_area
    params = dict(method="color", hsv_lower=(170, 120, 80), hsv_upper=(10, 255, 255), keep="all")
    percept = perceive(img, **params)
    check_rope(percept, drawn.astype(bool), rope_pts + 0.5)
    distractors = np.zeros_like(drawn)
    cv2.circle(distractors, (130, 85), 9, 1, -1)
    cv2.rectangle(distractors, (5, 5), (25, 20), 1, -1)
    assert not (mask_of(percept) & distractors.astype(bool)).any()
    assert percept.features["components"] == 1  # keep="all": the distractors fail the colour test


def test_keep_largest_drops_the_smaller_piece() -> None:
    img, drawn, centre = draw([(10, 30), (150, 30)], thickness=5)
    cv2.line(img, (40, 75), (70, 75), DARK, 5)
    piece = np.zeros_like(drawn, np.uint8)
    cv2.line(piece, (40, 75), (70, 75), 1, 5)
    largest = perceive(img)
    check_rope(largest, drawn, centre)
    assert not (mask_of(largest) & piece.astype(bool)).any()
    both = perceive(img, keep="all")
    assert both.features["components"] == 2
    check_rope(both, drawn | piece.astype(bool), centre)  # the path follows the longest piece


def test_spurs_are_ignored() -> None:
    img, _, centre = draw([(10, 50), (150, 50)], thickness=5)
    cv2.line(img, (80, 50), (86, 40), DARK, 3)  # a short branch off the rope
    percept = perceive(img)
    assert percept.found and percept.features["free_ends"] == 2
    ends = sorted([path_of(percept)[0], path_of(percept)[-1]], key=lambda p: p[0])
    assert np.linalg.norm(ends[0] - centre[0]) < 2 and np.linalg.norm(ends[1] - centre[1]) < 2
    assert np.allclose(path_of(percept)[:, 1], 50.5, atol=1.0)  # the path does not wander up the branch


def test_self_crossing_loop() -> None:
    s = np.linspace(-2.1, 2.1, 120)
    alpha = np.column_stack([80 + 18 * (s**2 - 2.2), 50 + 6 * (s**3 - 3 * s)]).round()  # an alpha loop
    img, drawn, centre = draw(alpha, thickness=5)
    percept = perceive(img)
    check_rope(percept, drawn, centre, len_tol=0.08)  # the walk goes round the loop, end to end
    assert percept.features["free_ends"] == 2


def test_closed_ring() -> None:
    img = np.full((100, 160, 3), LIGHT, np.uint8)
    cv2.circle(img, (80, 50), 30, DARK, 5)
    percept = perceive(img)
    assert percept.found and percept.features["free_ends"] == 0
    radii = np.linalg.norm(path_of(percept) - np.array([80.5, 50.5]), axis=1)
    assert np.allclose(radii, 30.0, atol=1.5)
    assert abs(polyline_length(path_of(percept)) - 2 * np.pi * 30) < 0.05 * 2 * np.pi * 30


def test_longest_skeleton_path_on_a_tree() -> None:
    skeleton = np.zeros((20, 40), bool)
    skeleton[10, 2:38] = True  # the rope
    skeleton[4:10, 20] = True  # a spur
    walk = longest_skeleton_path(skeleton)
    assert walk.free_ends == (True, True)
    assert {tuple(walk.pixels[0]), tuple(walk.pixels[-1])} == {(10, 2), (10, 37)}
    assert len(walk.pixels) == 36 and walk.length == pytest.approx(35.0)
    assert len(longest_skeleton_path(np.zeros((5, 5), bool)).pixels) == 0


def test_rope_leaving_the_image_ends_at_its_edge() -> None:
    img, _, _ = draw([(-20, 50), (100, 50)], thickness=5)
    path = path_of(perceive(img))
    assert abs(path[0][0] - 0.0) < 1.0 and abs(path[-1][0] - 100.5) < 1.5


def test_path_orientation_is_canonical() -> None:
    img, _, _ = draw([(150, 80), (10, 20)], thickness=5)
    path = path_of(perceive(img))
    assert path[0][1] < path[-1][1]  # starts at the end point that comes first in raster order


# ----------------------------------------------------------------------------------------- no rope


@pytest.mark.parametrize(
    ("img", "why"),
    [
        (np.zeros((20, 32, 3), np.uint8), "no contrast"),
        (np.full((100, 160, 3), 128, np.uint8), "no contrast"),
        (np.full((100, 160, 3), (10, 200, 40), np.uint8), "no contrast"),
    ],
)
def test_blank_and_uniform_images(img: np.ndarray, why: str) -> None:
    for method in ("otsu", "fixed"):
        percept = perceive(img, method=method)
        assert not percept.found and percept.reason.startswith("no rope found:") and why in percept.reason
        assert percept.mask is None and percept.path is None
        assert percept.image_size == (img.shape[1], img.shape[0])


def test_noisy_uniform_image() -> None:
    img = np.clip(np.random.default_rng(1).normal(128, 4, (100, 160, 3)), 0, 255).astype(np.uint8)
    percept = perceive(img)
    assert not percept.found and percept.reason.startswith("no rope found:")


def test_color_method_finds_nothing() -> None:
    img, _, _ = draw(s_curve(), thickness=5)  # a dark rope, but we look for red
    percept = perceive(img, method="color", hsv_lower=(170, 120, 80), hsv_upper=(10, 255, 255))
    assert not percept.found and "threshold" in percept.reason


def test_tiny_speck() -> None:
    img = np.full((100, 160, 3), LIGHT, np.uint8)
    img[50:52, 80:82] = DARK
    opened = perceive(img)
    assert not opened.found and "open_kernel" in opened.reason
    small = perceive(img, open_kernel=0)
    assert not small.found and "min_area_px" in small.reason


def test_blob_gives_short_skeleton() -> None:
    img = np.full((100, 160, 3), LIGHT, np.uint8)
    cv2.circle(img, (80, 50), 5, DARK, -1)
    percept = perceive(img, min_skeleton_px=8)
    assert not percept.found and "skeleton too short" in percept.reason


# ----------------------------------------------------------------------------------------- input checks


@pytest.mark.parametrize(
    "img",
    [
        np.zeros((20, 32, 3), np.uint16),
        np.zeros((20, 32), np.uint8),
        np.zeros((20, 32, 3), np.float32),
        np.zeros((20, 32, 4), np.uint8),
    ],
    ids=["uint16", "gray2d", "float", "rgba"],
)
def test_bad_images_raise(img: np.ndarray) -> None:
    with pytest.raises(InvalidInputError):
        perceive(img)


def test_observation_without_image_raises() -> None:
    with pytest.raises(InvalidInputError):
        ThresholdPerception().perceive(Observation(), rng=np.random.default_rng(0))


@pytest.mark.parametrize(
    "params",
    [
        {"bogus": 1},
        {"method": "canny"},
        {"polarity": "grey"},
        {"fixed_level": 256},
        {"blur_kernel": 4},
        {"blur_kernel": 0},
        {"open_kernel": -1},
        {"min_area_px": 0},
        {"keep": "smallest"},
        {"n_keypoints": 1},
        {"min_skeleton_px": 1},
        {"max_area_fraction": 0.0},
        {"max_area_fraction": 1.5},
        {"max_area_fraction": float("nan")},
        {"hsv_lower": (180, 0, 0)},
        {"hsv_upper": (10, 256, 255)},
        {"hsv_lower": (0, 0), "hsv_upper": (179, 255, 255)},
        {"hsv_lower": (0, 200, 0), "hsv_upper": (179, 100, 255)},
        {"hsv_lower": (0, 0, 90), "hsv_upper": (179, 255, 80)},
    ],
)
def test_config_rejects(params: dict[str, Any]) -> None:
    with pytest.raises(ValidationError):
        ThresholdConfig(**params)
    with pytest.raises(InputError):
        ThresholdPerception(params)


def test_config_defaults_and_frozen() -> None:
    config = ThresholdConfig()
    assert config.method == "otsu" and config.n_keypoints == 64 and config.max_area_fraction == 0.5
    assert ThresholdConfig(hsv_lower=(170, 0, 0), hsv_upper=(10, 255, 255)).hsv_lower == (170, 0, 0)
    with pytest.raises(ValidationError):
        config.method = "color"
    component = ThresholdPerception(ThresholdConfig(n_keypoints=8))
    assert component.config.n_keypoints == 8


def test_deterministic() -> None:
    img, _, _ = draw(u_curve(), thickness=5, noise=10.0)
    component = ThresholdPerception()
    first = component.perceive(observe(img), rng=np.random.default_rng(0))
    second = component.perceive(observe(img.copy()), rng=np.random.default_rng(123))
    assert np.array_equal(path_of(first), path_of(second)) and np.array_equal(mask_of(first), mask_of(second))
    assert first.features == second.features
