from __future__ import annotations

import itertools

import numpy as np
import pytest

from manipipe.core.errors import InvalidInputError
from manipipe.plugins.tasks.rope_reshape.dlo import rasterize_path, resample_path


def brute_force(path: np.ndarray, width: int, height: int, thickness: float) -> np.ndarray:
    vv, uu = np.mgrid[0:height, 0:width]
    pts = np.stack([uu.ravel() + 0.5, vv.ravel() + 0.5], axis=1)
    best = np.full(len(pts), np.inf)
    for p, q in itertools.pairwise(path):
        d = q - p
        t = np.clip(((pts - p) @ d) / (d @ d), 0.0, 1.0)
        e = pts - p - t[:, None] * d
        best = np.minimum(best, np.sum(e * e, axis=1))
    return (best <= (thickness / 2) ** 2).reshape(height, width)


def test_horizontal_segment_by_hand():
    # Centres at distance exactly 1 are inside a rope of thickness 2 (round caps).
    mask = rasterize_path([[2.5, 5.5], [7.5, 5.5]], width=10, height=12, thickness_px=2.0)
    expected = np.zeros((12, 10), dtype=bool)
    expected[4, 2:8] = True
    expected[6, 2:8] = True
    expected[5, 1:9] = True
    assert mask.dtype == bool
    np.testing.assert_array_equal(mask, expected)


def test_thin_diagonal_and_corner():
    diag = rasterize_path([[0.5, 0.5], [4.5, 4.5]], width=5, height=5, thickness_px=0.2)
    np.testing.assert_array_equal(diag, np.eye(5, dtype=bool))
    corner = rasterize_path([[0.5, 0.5], [4.5, 0.5], [4.5, 4.5]], width=5, height=5, thickness_px=0.5)
    expected = np.zeros((5, 5), dtype=bool)
    expected[0, :] = True
    expected[:, 4] = True
    np.testing.assert_array_equal(corner, expected)


def test_segments_outside_the_image():
    assert not rasterize_path([[-20.0, -20.0], [-5.0, -3.0]], width=5, height=5, thickness_px=2.0).any()
    mask = rasterize_path([[-10.0, 2.5], [3.5, 2.5]], width=5, height=5, thickness_px=1.0)
    expected = np.zeros((5, 5), dtype=bool)
    expected[2, 0:4] = True
    np.testing.assert_array_equal(mask, expected)


def test_matches_brute_force_on_random_path():
    rng = np.random.default_rng(7)
    path = resample_path(rng.uniform([-5.0, -5.0], [101.0, 65.0], size=(12, 2)), 64)
    np.testing.assert_array_equal(
        rasterize_path(path, width=96, height=60, thickness_px=3.3), brute_force(path, 96, 60, 3.3)
    )


def test_a_full_size_raster_covers_the_path_and_nothing_far_from_it():
    t = np.linspace(0.0, 1.0, 64)
    path = np.stack([60 + 840 * t, 300 + 200 * np.sin(6 * t)], axis=1)
    mask = rasterize_path(path, width=960, height=600, thickness_px=12.0)
    assert mask.shape == (600, 960)
    assert mask[300, 60] and not mask[0, 0]
    rows, cols = np.nonzero(mask)
    dense = resample_path(path, 2000)
    centres = np.column_stack([cols + 0.5, rows + 0.5])
    nearest = np.min(np.linalg.norm(centres[::50, None, :] - dense[None, :, :], axis=2), axis=1)
    assert nearest.max() <= 6.0 + 1.0  # half the thickness (and a pixel's reach)


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"thickness_px": 0.0}, "thickness_px"),
        ({"thickness_px": float("nan")}, "thickness_px"),
        ({"width": 0}, "width"),
        ({"height": 1.5}, "height"),
        ({"path_px": [[1.0, 1.0]]}, "path_px"),
    ],
)
def test_validation(kwargs, fragment):
    args = {"path_px": [[0.0, 0.0], [3.0, 3.0]], "width": 5, "height": 5, "thickness_px": 1.0, **kwargs}
    with pytest.raises(InvalidInputError, match=fragment):
        rasterize_path(**args)


def test_a_coarse_grid_of_a_large_image_is_the_full_size_rasters_grid():
    from manipipe.plugins.tasks.rope_reshape.dlo.grid import spatial_grid
    from manipipe.plugins.tasks.rope_reshape.dlo.raster import coarse_grid

    # a diagonal rope across a 960 x 600 image: drawn at 240 x 150 (a quarter), the same 10 x 16 cells
    path = np.column_stack([np.linspace(30.0, 930.0, 40), np.linspace(40.0, 560.0, 40)])
    full = spatial_grid(rasterize_path(path, width=960, height=600, thickness_px=12.0), rows=10, cols=16,
                        threshold=0.1)
    coarse = coarse_grid(path, width=960, height=600, thickness_px=12.0, rows=10, cols=16, threshold=0.1)
    assert coarse.shape == (10, 16) and coarse.sum() >= 16
    assert np.count_nonzero(coarse != full) <= 2  # only cells at the threshold's edge may differ
