"""Release-aware feature planes of the rope state (``State.features`` of every ``grid_path`` state).

The DQN's value of grasping cell ``(i, j)`` depends on where the projection rule will release
that grasp (the grasp's key point index projected onto the target path, paper Sec. V-C), which
is not local in the grid: the release cell can be anywhere on the target. These planes put that
displacement in the grasp cell itself, so a convolution sees it where it decides (a learner uses
them only when told to: the ``dqn``'s ``input_features``; the paper's state is the grid alone):

- ``release_drow``, ``release_dcol``: the release cell minus the grasp cell, in rows / cols,
  divided by the grid's rows / cols (in [-1, 1]);
- ``release_distance``: that displacement's length in cells over the grid's diagonal (in [0, 1]).

Cells not showing the rope hold 0 in every plane (a void grasp releases where it grasped).
"""

from __future__ import annotations

import numpy as np

from manipipe.core.types import FloatArray

from .dlo.grid import cell_of_pixel, key_point_in_cell
from .dlo.release import projection_index

__all__ = ["FEATURE_PLANES", "release_offset_planes"]

FEATURE_PLANES: dict[str, tuple[str, ...]] = {
    "release_offset": ("release_drow", "release_dcol", "release_distance"),
}
"""Each ``grid_path`` feature name and the planes it adds to ``State.features``."""


def release_offset_planes(current_grid: np.ndarray, current_path: FloatArray | None, target_path: FloatArray, *,
                          height: int, width: int) -> dict[str, FloatArray]:
    """The ``release_offset`` planes of a state (see the module docstring).

    Args:
        current_grid: ``M_t`` (rows x cols, 0/1).
        current_path: the current key-point path in pixels (None or < 2 points: all planes 0).
        target_path: the target path in pixels, oriented like the current one (A* nearest A).
        height: the camera image's height in pixels.
        width: the camera image's width in pixels.
    """
    rows, cols = current_grid.shape
    drow = np.zeros((rows, cols))
    dcol = np.zeros((rows, cols))
    if current_path is not None and len(current_path) >= 2 and len(target_path) >= 1:
        n, m = len(current_path), len(target_path)
        for i, j in zip(*np.nonzero(current_grid), strict=True):
            k = key_point_in_cell(current_path, int(i), int(j), height=height, width=width, rows=rows, cols=cols)
            s = projection_index(k, n=n, m=m)
            ri, rj = cell_of_pixel(float(target_path[s, 0]), float(target_path[s, 1]), height=height, width=width,
                                   rows=rows, cols=cols)
            drow[i, j], dcol[i, j] = ri - i, rj - j
    distance = np.hypot(drow, dcol) / float(np.hypot(rows, cols))
    return {"release_drow": drow / rows, "release_dcol": dcol / cols, "release_distance": distance}
