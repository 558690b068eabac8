"""The ``drag_outcome`` feature of ``grid_path`` states: a drag model's predicted overlap gain per rope cell.

The geometry is this package's hand-checked one (``test_grid_path_representation``): a 160 x 100
overhead image, a 10 x 16 grid of 10 x 10 pixel cells, a straight target along grid row 4.
"""

from __future__ import annotations

import numpy as np
import pytest

from manipipe.core.errors import InputError
from manipipe.core.types import Percept
from manipipe.plugins.tasks.rope_reshape.dlo.grid import spatial_grid
from manipipe.plugins.tasks.rope_reshape.dlo.raster import rasterize_path, rope_width_px
from manipipe.plugins.tasks.rope_reshape.features import drag_gain_plane
from manipipe.plugins.tasks.rope_reshape.representation import GridPathRepresentation
from manipipe.registry import get_registry

from .test_grid_path_representation import COLS, ROWS, H, W, represent, row4_goal

TARGET = np.column_stack([np.linspace(5.0, 155.0, 16), np.full(16, 45.0)])
"""The target path of :func:`row4_goal` in pixels, from u = 5 to u = 155 (oriented like the ropes below)."""


def _bent_rope() -> np.ndarray:
    """The target's path with its last four key points turned up at u = 115 (grid column 11), 10 px apart."""
    rope = TARGET.copy()
    rope[12:, 0] = 115.0
    rope[12:, 1] = [35.0, 25.0, 15.0, 5.0]
    return rope


def _plane(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mask = rasterize_path(path, width=W, height=H, thickness_px=4.0)
    grid = spatial_grid(mask, rows=ROWS, cols=COLS, threshold=0.1)
    target = spatial_grid(rasterize_path(TARGET, width=W, height=H, thickness_px=4.0), rows=ROWS, cols=COLS,
                          threshold=0.1)
    gain = drag_gain_plane(grid, target, path, mask, TARGET, height=H, width=W, grid_threshold=0.1,
                           bends=(0.0, 2.0))["drag_gain"]
    return gain, grid


def test_putting_the_bent_end_back_is_the_predicted_best_grasp_and_a_grasp_in_place_changes_nothing():
    rope = _bent_rope()
    gain, grid = _plane(rope)
    assert gain.shape == (ROWS, COLS)
    assert not gain[grid == 0].any()  # a cell without rope is not graspable: 0
    assert np.all((gain >= -1.0) & (gain <= 1.0))
    end_cell = (0, 11)  # the turned-up end (u = 115, v = 5): released on the target's last point
    assert grid[end_cell] == 1
    assert gain[end_cell] > 0.0
    assert gain[end_cell] == gain.max()
    # a key point already on the target is released where it lies: the drag model moves nothing
    assert gain[4, 3] == pytest.approx(0.0)


def test_a_rope_on_its_target_gains_nothing_and_a_rope_without_a_path_gives_zeros():
    gain, grid = _plane(TARGET.copy())
    assert grid.any() and not gain.any()
    mask = rasterize_path(TARGET, width=W, height=H, thickness_px=4.0)
    target = spatial_grid(mask, rows=ROWS, cols=COLS, threshold=0.1)
    assert not drag_gain_plane(target, target, None, mask, TARGET, height=H, width=W, grid_threshold=0.1,
                               bends=(0.0,))["drag_gain"].any()


def test_the_rope_width_is_its_mask_area_over_its_path_length():
    path = np.array([[10.0, 50.0], [110.0, 50.0]])
    mask = np.zeros((H, W), dtype=bool)
    mask[48:52, 10:110] = True
    assert rope_width_px(mask, path) == pytest.approx(4.0)
    assert rope_width_px(None, path) == 3.0 and rope_width_px(mask, path[:1]) == 3.0


def test_states_carry_the_planes_their_representation_is_asked_for():
    percept = Percept(found=True, mask=rasterize_path(_bent_rope(), width=W, height=H, thickness_px=4.0),
                      path=_bent_rope())
    default = represent(GridPathRepresentation({}), percept, row4_goal(right_to_left=False))
    assert set(default.features) == {"release_drow", "release_dcol", "release_distance"}
    both = represent(GridPathRepresentation({"features": ["release_offset", "drag_outcome"]}), percept,
                     row4_goal(right_to_left=False))
    assert set(both.features) == {"release_drow", "release_dcol", "release_distance", "drag_gain"}
    gain = both.features["drag_gain"]
    best = np.unravel_index(int(np.argmax(gain)), gain.shape)
    assert gain[best] > 0.0 and best[1] == 11 and best[0] <= 3  # a grasp on the turned-up part
    drag_only = represent(GridPathRepresentation({"features": ["drag_outcome"]}), percept,
                          row4_goal(right_to_left=False))
    assert set(drag_only.features) == {"drag_gain"}
    np.testing.assert_array_equal(drag_only.features["drag_gain"], both.features["drag_gain"])


@pytest.mark.parametrize(("params", "fragment"), [
    ({"features": ["drag_outcome", "drag_outcome"]}, "features names a feature twice"),
    ({"features": ["drag"]}, "'release_offset' or 'drag_outcome'"),
    ({"drag_bends": []}, "drag_bends"),
])
def test_bad_feature_params_are_refused_in_one_line(params, fragment):
    with pytest.raises(InputError) as caught:
        get_registry().build("representation", "grid_path", params)
    message = str(caught.value)
    assert fragment in message and "\n" not in message
