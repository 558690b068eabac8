"""Rope (DLO) reshaping domain math: spatial grid, key-point paths, state, reward and release.

Everything here is pure numpy and follows the pick-and-drop DLO reshaping paper (spatial grid
matrix, Eq. 1 state, overlap score, Eq. 3 reward and the projection release rule).
"""

from .grid import (
    cell_bounds,
    cell_center,
    cell_from_index,
    cell_index,
    cell_of_pixel,
    grid_edges,
    spatial_grid,
)
from .path import (
    as_path,
    nearest_path_index,
    orient_like,
    path_endpoints,
    path_length,
    path_tangent,
    resample_path,
    scale_to_length,
)
from .raster import rasterize_path
from .release import (
    ReleasePlan,
    oriented_angle,
    plan_projection_release,
    project_release,
    projection_index,
    release_rotation,
    window_line_angle,
    wrap_angle,
)
from .state import (
    CELL_BACKGROUND,
    CELL_CURRENT_ONLY,
    CELL_OVERLAP,
    CELL_TARGET_ONLY,
    DEFAULT_REWARD_GAIN,
    combine_state,
    is_void_grasp,
    overlap_score,
    reshaping_reward,
)
from .targets import (
    SHAPE_FAMILIES,
    SHAPES,
    ShapeSpec,
    TargetShape,
    load_target_file,
    make_shape,
    shape_names,
    target_library,
)

__all__ = [
    "CELL_BACKGROUND",
    "CELL_CURRENT_ONLY",
    "CELL_OVERLAP",
    "CELL_TARGET_ONLY",
    "DEFAULT_REWARD_GAIN",
    "SHAPES",
    "SHAPE_FAMILIES",
    "ReleasePlan",
    "ShapeSpec",
    "TargetShape",
    "as_path",
    "cell_bounds",
    "cell_center",
    "cell_from_index",
    "cell_index",
    "cell_of_pixel",
    "combine_state",
    "grid_edges",
    "is_void_grasp",
    "load_target_file",
    "make_shape",
    "nearest_path_index",
    "orient_like",
    "oriented_angle",
    "overlap_score",
    "path_endpoints",
    "path_length",
    "path_tangent",
    "plan_projection_release",
    "project_release",
    "projection_index",
    "rasterize_path",
    "release_rotation",
    "resample_path",
    "reshaping_reward",
    "scale_to_length",
    "shape_names",
    "spatial_grid",
    "target_library",
    "window_line_angle",
    "wrap_angle",
]
