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

Asked for by name (``grid_path``'s ``features``; ``release_offset`` by default), a model-based plane:

- ``drag_gain`` (feature ``drag_outcome``): the relative overlap gain ``(rho' - rho) / (1 - rho)``
  (the increment term of Eq. 3, in [-1, 1]) that grasping the cell would give if the rope followed
  a follow-the-leader drag model of its perceived key-point path (:mod:`.dlo.drag`): the grasped key
  point is put on its projected release point and the rest follows where pulled, spread over each
  of ``bends`` stiffness widths and averaged. A prior a learner can correct, not the simulator's
  outcome: on recorded demonstrations its own greedy pick is the simulated best cell in 44 % of
  unseen states, a trained network's 30-37 % (``benchmarks/results/dqn_mujoco/offline_drag.md``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from manipipe.core.types import FloatArray

from .dlo.drag import stiff_drag
from .dlo.grid import cell_of_pixel, key_point_in_cell
from .dlo.raster import coarse_grid, rope_width_px
from .dlo.release import projection_index
from .dlo.state import combine_state, overlap_score

__all__ = ["FEATURE_PLANES", "drag_gain_plane", "release_offset_planes"]

FEATURE_PLANES: dict[str, tuple[str, ...]] = {
    "release_offset": ("release_drow", "release_dcol", "release_distance"),
    "drag_outcome": ("drag_gain",),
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


def drag_gain_plane(current_grid: np.ndarray, target_grid: np.ndarray, current_path: FloatArray | None,
                    current_mask: np.ndarray | None, target_path: FloatArray, *, height: int, width: int,
                    grid_threshold: float, bends: Sequence[float]) -> dict[str, FloatArray]:
    """The ``drag_outcome`` plane of a state (``drag_gain``; see the module docstring).

    Args:
        current_grid: ``M_t`` (rows x cols, 0/1).
        target_grid: ``M*`` (rows x cols, 0/1).
        current_path: the current key-point path in pixels (None or < 2 points: the plane is 0).
        current_mask: the current rope mask (its width in pixels is area over path length; 3 px without one).
        target_path: the target path in pixels, oriented like the current one (A* nearest A).
        height: the camera image's height in pixels.
        width: the camera image's width in pixels.
        grid_threshold: ``g_Th`` of the predicted grids (the representation's own).
        bends: the drag model's stiffness widths in key points (0: plain follow-the-leader); the gain is their mean.
    """
    rows, cols = current_grid.shape
    gain = np.zeros((rows, cols))
    if current_path is None or len(current_path) < 2 or len(target_path) < 1 or not len(bends):
        return {"drag_gain": gain}
    rho = overlap_score(combine_state(current_grid, target_grid))
    if rho >= 1.0:
        return {"drag_gain": gain}
    path = np.asarray(current_path, dtype=np.float64)
    segment = float(np.mean(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    thickness = rope_width_px(current_mask, path)
    n, m = len(path), len(target_path)
    for i, j in zip(*np.nonzero(current_grid), strict=True):
        k = key_point_in_cell(path, int(i), int(j), height=height, width=width, rows=rows, cols=cols)
        release = np.asarray(target_path[projection_index(k, n=n, m=m)], dtype=np.float64)
        predicted = 0.0
        for bend in bends:
            moved = stiff_drag(path, k, release, segment=segment, bend=float(bend))
            grid = coarse_grid(moved, width=width, height=height, thickness_px=thickness, rows=rows, cols=cols,
                               threshold=grid_threshold)
            predicted += overlap_score(combine_state(grid, target_grid)) / len(bends)
        gain[i, j] = (predicted - rho) / (1.0 - rho)
    return {"drag_gain": gain}
