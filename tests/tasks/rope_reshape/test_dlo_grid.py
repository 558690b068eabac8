from __future__ import annotations

import numpy as np
import pytest

from manipipe.core.errors import InvalidInputError
from manipipe.plugins.tasks.rope_reshape.dlo import (
    cell_bounds,
    cell_center,
    cell_from_index,
    cell_index,
    cell_of_pixel,
    grid_edges,
    spatial_grid,
)


def hand_mask() -> np.ndarray:
    """20 x 32 mask -> 2 x 2 pixel windows for a 10 x 16 grid."""
    mask = np.zeros((20, 32), dtype=bool)
    mask[0, 0] = True  # cell (0, 0): 1/4
    mask[0, 2] = mask[1, 3] = True  # cell (0, 1): 2/4
    mask[6, 10] = mask[6, 11] = mask[7, 10] = True  # cell (3, 5): 3/4
    mask[18:20, 30:32] = True  # cell (9, 15): 4/4
    return mask


def expected(cells) -> np.ndarray:
    grid = np.zeros((10, 16), dtype=np.uint8)
    for i, j in cells:
        grid[i, j] = 1
    return grid


@pytest.mark.parametrize(
    ("threshold", "cells"),
    [
        (0.1, [(0, 0), (0, 1), (3, 5), (9, 15)]),
        (0.25, [(0, 0), (0, 1), (3, 5), (9, 15)]),
        (0.26, [(0, 1), (3, 5), (9, 15)]),
        (0.5, [(0, 1), (3, 5), (9, 15)]),
        (0.75, [(3, 5), (9, 15)]),
        (1.0, [(9, 15)]),
    ],
)
def test_spatial_grid_hand_mask(threshold, cells):
    grid = spatial_grid(hand_mask(), rows=10, cols=16, threshold=threshold)
    assert grid.dtype == np.uint8
    assert grid.shape == (10, 16)
    np.testing.assert_array_equal(grid, expected(cells))


def test_spatial_grid_defaults_and_numeric_masks():
    mask = hand_mask()
    np.testing.assert_array_equal(spatial_grid(mask), expected([(0, 0), (0, 1), (3, 5), (9, 15)]))
    np.testing.assert_array_equal(
        spatial_grid(mask.astype(np.uint8) * 255, threshold=0.5), spatial_grid(mask, threshold=0.5)
    )
    np.testing.assert_array_equal(spatial_grid(mask.astype(float), threshold=0.5), spatial_grid(mask, threshold=0.5))


def test_grid_edges_not_divisible_round_half_up():
    rows, cols = grid_edges(height=25, width=35, rows=10, cols=16)
    # i * 2.5 rounded half up; j * 35 / 16 rounded half up (17.5 -> 18).
    assert rows.tolist() == [0, 3, 5, 8, 10, 13, 15, 18, 20, 23, 25]
    assert cols.tolist() == [0, 2, 4, 7, 9, 11, 13, 15, 18, 20, 22, 24, 26, 28, 31, 33, 35]


def test_spatial_grid_not_divisible_uses_window_sizes():
    mask = np.zeros((25, 35), dtype=bool)
    mask[0, 0] = True  # cell (0, 0) is rows 0..2 x cols 0..1: 1/6
    mask[3, 0] = True  # cell (1, 0) is rows 3..4 x cols 0..1: 1/4
    grid = spatial_grid(mask, threshold=0.2)
    assert grid[0, 0] == 0
    assert grid[1, 0] == 1
    assert grid.sum() == 1
    assert spatial_grid(mask, threshold=1.0 / 6.0)[0, 0] == 1


def test_cell_geometry_960x600():
    size = {"height": 600, "width": 960}
    assert cell_bounds(0, 0, **size) == (0, 60, 0, 60)
    assert cell_bounds(9, 15, **size) == (540, 600, 900, 960)
    assert cell_bounds(3, 5, **size) == (180, 240, 300, 360)
    assert cell_center(0, 0, **size) == (30.0, 30.0)
    assert cell_center(9, 15, **size) == (930.0, 570.0)
    assert cell_of_pixel(59.99, 59.99, **size) == (0, 0)
    assert cell_of_pixel(60.0, 0.0, **size) == (0, 1)
    assert cell_of_pixel(330.0, 210.0, **size) == (3, 5)
    assert cell_of_pixel(-5.0, 1000.0, **size) == (9, 0)
    assert cell_of_pixel(2000.0, -1.0, **size) == (0, 15)
    for i in range(10):
        for j in range(16):
            assert cell_of_pixel(*cell_center(i, j, **size), **size) == (i, j)


def test_cell_index_round_trip():
    assert cell_index(0, 0, 16) == 0
    assert cell_index(3, 5, 16) == 53
    assert cell_index(9, 15, 16) == 159
    assert cell_from_index(53, 16) == (3, 5)
    assert [cell_from_index(cell_index(i, j, 16), 16) for i in range(10) for j in range(16)] == [
        (i, j) for i in range(10) for j in range(16)
    ]


@pytest.mark.parametrize(
    ("call", "fragment"),
    [
        (lambda: spatial_grid(np.zeros((2, 20, 32))), "mask"),
        (lambda: spatial_grid(np.full((20, 32), np.nan)), "mask.*finite"),
        (lambda: spatial_grid(np.zeros((20, 32)), threshold=0.0), "threshold"),
        (lambda: spatial_grid(np.zeros((20, 32)), threshold=1.5), "threshold"),
        (lambda: spatial_grid(np.zeros((5, 32))), "rows"),
        (lambda: spatial_grid(np.zeros((20, 32)), cols=0), "cols"),
        (lambda: cell_bounds(10, 0, height=600, width=960), "i"),
        (lambda: cell_bounds(0, 16, height=600, width=960), "j"),
        (lambda: cell_of_pixel(float("nan"), 0.0, height=600, width=960), "u"),
        (lambda: cell_index(0, 16, 16), "j"),
        (lambda: cell_from_index(-1, 16), "a"),
    ],
)
def test_validation(call, fragment):
    with pytest.raises(InvalidInputError, match=fragment):
        call()
