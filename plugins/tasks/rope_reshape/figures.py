"""The rope application's episode figures: Fig. 4-style montages and Fig. 7-8-style binarized sequences (PNG).

State cells are drawn like the paper's figures: black background (0), dark grey target only (1),
white current only (2), light grey overlap (3). On camera images the grasp point is a red circle
and the release point a green one; on Q-value maps the chosen grasp cell is a red star.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from manipipe.core.episode import Frame
from manipipe.core.figures import finite_range, pyplot, save_figure

from .dlo.state import overlap_score

STATE_COLOURS = np.array([[0, 0, 0], [90, 90, 90], [255, 255, 255], [190, 190, 190]], dtype=np.uint8)
"""RGB of state values 0 (background), 1 (target only), 2 (current only), 3 (overlap)."""

Q_COLOURMAP = "viridis"
"""Matplotlib colour map of the Q-value heat maps (one colour scale per panel)."""

SUCCESS_RHO = 0.9
"""The paper's success overlap score: a final state with ``rho >= 0.9`` reached the target shape."""


def state_image(grid: np.ndarray) -> np.ndarray:
    """The state grid as an RGB image, one pixel per cell, in the paper's grey levels."""
    return np.asarray(STATE_COLOURS[np.clip(grid.astype(int), 0, 3)], dtype=np.uint8)


def overlap_rho(grid: np.ndarray) -> float:
    """The overlap score rho of a state grid drawn in a figure (Eq. 2 via :func:`~.dlo.state.overlap_score`)."""
    return float(overlap_score(np.clip(np.asarray(grid).astype(int), 0, 3)))


def marked_cell(q_values: np.ndarray | None, action_cell: tuple[int, int] | None = None) -> tuple[int, int] | None:
    """The cell (row, col) a Q-value map marks with the red star.

    Args:
        q_values: The Q-value map (rows x cols), or None.
        action_cell: The chosen grasp cell; when given it wins over the argmax (e.g. an exploratory action).

    Returns:
        ``action_cell`` when given, else the (row, col) of the highest finite Q value (first one on ties), or None
        when there is neither an action nor a finite Q value.
    """
    if action_cell is not None:
        return int(action_cell[0]), int(action_cell[1])
    if q_values is None:
        return None
    q = np.asarray(q_values, dtype=float)
    if q.ndim != 2 or q.size == 0 or not np.isfinite(q).any():
        return None
    flat = int(np.argmax(np.where(np.isfinite(q), q, -np.inf)))
    row, col = np.unravel_index(flat, q.shape)
    return int(row), int(col)


def q_value_map_image(q_values: np.ndarray, *, colourmap: str = Q_COLOURMAP) -> np.ndarray:
    """The Q-value map as an RGB heat map, one pixel per cell, scaled to its own min..max.

    Args:
        q_values: The Q-value map (rows x cols); non-finite cells are drawn black.
        colourmap: A matplotlib colour map name.

    Returns:
        A rows x cols x 3 uint8 image (a constant map is drawn in the colour map's lowest colour).

    Raises:
        ValueError: When ``q_values`` is not a 2-D array.
    """
    q = np.asarray(q_values, dtype=float)
    if q.ndim != 2:
        raise ValueError(f"q_value_map_image: expected a 2-D Q-value map, got shape {q.shape}")
    finite = np.isfinite(q)
    low, high = finite_range(q)
    span = high - low
    scaled = np.where(finite, (q - low) / span if span > 0 else 0.0, 0.0)
    pyplot()
    from matplotlib import colormaps

    rgba = colormaps[colourmap](np.clip(scaled, 0.0, 1.0))
    rgb = np.asarray(np.round(rgba[..., :3] * 255.0), dtype=np.uint8)
    rgb[~finite] = 0
    return rgb


def binarize(rgb: np.ndarray) -> np.ndarray:
    """A binary rope mask from a camera image by grey-level (Otsu) thresholding.

    The rope is taken to be the minority side of the threshold (a thin object on a larger background), so both a
    dark rope on a light table and a light rope on a dark one come out white-on-black.

    Args:
        rgb: An HxWx3 (or HxW grey) image.

    Returns:
        An HxW bool mask, True on the rope.
    """
    image = np.asarray(rgb, dtype=float)
    grey = image[..., :3].mean(axis=-1) if image.ndim == 3 else image
    if grey.size == 0 or float(grey.max()) == float(grey.min()):
        return np.zeros(grey.shape, dtype=bool)
    from skimage.filters import threshold_otsu

    threshold = float(threshold_otsu(grey, nbins=256))  # type: ignore[no-untyped-call]
    bright = grey > threshold
    return np.asarray(bright if np.count_nonzero(bright) <= bright.size / 2 else ~bright, dtype=bool)


def _bare(axis: Any) -> None:
    axis.set_xticks([])
    axis.set_yticks([])


def _step_title(k: int, count: int) -> str:
    return f"t={k}" if k < count - 1 else f"t={k} (final)"


def _draw_camera(plt: Any, axis: Any, frame: Frame) -> None:
    axis.imshow(frame.rgb)
    radius = max(3.0, frame.rgb.shape[1] / 60)
    for point, colour in ((frame.grasp_px, "red"), (frame.release_px, "lime")):
        if point is not None:
            axis.add_patch(plt.Circle((float(point[0]), float(point[1])), radius=radius, fill=False, color=colour,
                                      linewidth=1.5))


def _draw_q_map(axis: Any, frame: Frame) -> None:
    if frame.q_values is None:
        axis.text(0.5, 0.5, "no Q map", ha="center", va="center", fontsize=7, transform=axis.transAxes)
        axis.set_facecolor("0.92")
        return
    q = np.asarray(frame.q_values, dtype=float)
    low, high = finite_range(q)
    axis.imshow(np.where(np.isfinite(q), q, np.nan), cmap=Q_COLOURMAP, vmin=low, vmax=high if high > low else low + 1,
                interpolation="nearest")
    cell = marked_cell(q, frame.action_cell)
    if cell is not None:
        axis.plot([cell[1]], [cell[0]], marker="*", color="red", markersize=9, markeredgecolor="white",
                  markeredgewidth=0.5, linestyle="none")
    axis.set_xlabel(f"Q {low:.2g}..{high:.2g}", fontsize=7)


def _episode_montage_figure(frames: Sequence[Frame], title: str) -> Any:
    plt = pyplot()
    columns = max(1, len(frames))
    with_q = any(frame.q_values is not None for frame in frames)
    rows = 3 if with_q else 2
    fig, axes = plt.subplots(rows, columns, figsize=(2.2 * columns, 1.6 * rows + 0.4), squeeze=False)
    for k, frame in enumerate(frames):
        camera, state = axes[0][k], axes[1][k]
        _draw_camera(plt, camera, frame)
        state.imshow(state_image(frame.grid), interpolation="nearest")
        state.set_xlabel(f"\u03c1={overlap_rho(frame.grid):.2f}", fontsize=7)
        camera.set_title(_step_title(k, len(frames)), fontsize=8)
        if with_q:
            _draw_q_map(axes[2][k], frame)
    for axis in np.ravel(axes):
        _bare(axis)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def episode_montage(frames: Sequence[Frame], path: Path, *, title: str) -> Path:
    """Write a Fig. 4 style montage of an episode, one column per step.

    Rows: the camera image (grasp point red circle, release point green circle); the state grid with the step's
    overlap score ``rho`` underneath; and, when any frame carries ``q_values``, the Q-value map as a heat map (own
    colour scale per panel, min..max underneath) with the chosen cell (``action_cell``, else the argmax) as a red star.

    Args:
        frames: The episode's frames, in step order.
        path: The PNG to write (parent folders are created).
        title: The figure's title.

    Returns:
        ``path``.
    """
    return save_figure(_episode_montage_figure(frames, title), path, dpi=90)


def _frame_mask(frame: Frame) -> np.ndarray:
    return np.asarray(frame.mask, dtype=bool) if frame.mask is not None else binarize(frame.rgb)


def _binarized_sequence_figure(frames: Sequence[Frame], title: str) -> Any:
    if not frames:
        raise ValueError("binarized_sequence: no frames to draw")
    plt = pyplot()
    columns = len(frames)
    fig, axes = plt.subplots(2, columns, figsize=(1.9 * columns, 3.0), squeeze=False)
    for k, frame in enumerate(frames):
        image, state = axes[0][k], axes[1][k]
        image.imshow(_frame_mask(frame), cmap="gray", vmin=0, vmax=1, interpolation="nearest")
        image.set_title(_step_title(k, columns), fontsize=8)
        state.imshow(state_image(frame.grid), interpolation="nearest")
        if k == columns - 1:
            rho = overlap_rho(frame.grid)
            mark = " \u2265 0.9" if rho >= SUCCESS_RHO else ""
            state.set_xlabel(f"\u03c1={rho:.2f}{mark}", fontsize=8)
        _bare(image)
        _bare(state)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def binarized_sequence(frames: Sequence[Frame], path: Path, *, title: str) -> Path:
    """Write a Fig. 7-8 style sequence: per step the binarized image above the state grid.

    The binarized image is the frame's ``mask`` white-on-black, or a grey-level thresholding of its ``rgb`` when it
    has no mask; the final state is labelled with its overlap score ``rho``.

    Args:
        frames: The episode's frames, in step order.
        path: The PNG to write (parent folders are created).
        title: The figure's title.

    Returns:
        ``path``.

    Raises:
        ValueError: When ``frames`` is empty.
    """
    return save_figure(_binarized_sequence_figure(frames, title), path, dpi=90)
