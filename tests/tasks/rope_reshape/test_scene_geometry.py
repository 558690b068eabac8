"""The default rope_on_table geometry: the image is all table and a rope covers many grid cells."""

from __future__ import annotations

import numpy as np

from manipipe.plugins.tasks.rope_reshape.dlo.grid import spatial_grid
from manipipe.plugins.tasks.rope_reshape.dlo.raster import rasterize_path
from manipipe.plugins.tasks.rope_reshape.scene_config import RopeOnTableConfig


def test_default_view_is_the_table_and_cells_are_5cm():
    config = RopeOnTableConfig()
    width, height = config.camera.view_extent()
    assert abs(width - 0.80) < 0.005 and abs(height - 0.50) < 0.005
    assert abs(width / 16 - 0.05) < 0.001 and abs(height / 10 - 0.05) < 0.001
    x0, x1, y0, y1 = config.workspace()
    assert config.table.size_x >= x1 - x0 and config.table.size_y >= y1 - y0  # every pixel sees the table
    camera = config.camera_model()
    corners = camera.project(np.array([[x0, y1, 0.0], [x1, y0, 0.0]]))
    np.testing.assert_allclose(corners, [[0.0, 0.0], [960.0, 600.0]], atol=0.5)


def test_a_straight_rope_covers_ten_or_more_cells_at_the_default_threshold():
    config = RopeOnTableConfig()
    camera = config.camera_model()
    for angle in (0.0, 0.4, np.pi / 2):
        t = np.linspace(-0.5, 0.5, 36) * config.rope.length
        world = np.column_stack([t * np.cos(angle), t * np.sin(angle), np.zeros_like(t)])
        pixels = camera.project(world)
        diameter_px = 2 * config.rope.radius * camera.fx / config.camera.distance
        mask = rasterize_path(pixels, width=camera.width, height=camera.height, thickness_px=diameter_px)
        cells = int(spatial_grid(mask, threshold=0.1).sum())
        assert cells >= 10, (angle, cells)
