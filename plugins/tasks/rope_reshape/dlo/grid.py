"""Spatial grid model of a DLO mask (paper Sec. V-B.2).

The ``h x w`` mask is split into ``rows x cols`` windows. Window edges are the integers
``round(i * h / rows)`` and ``round(j * w / cols)``, rounding halves up (``floor(x + 1/2)``,
computed exactly in integers), so every window has ``h / rows x w / cols`` pixels when the sizes
divide. A cell is 1 when the mean of the binary mask over its window is ``>= threshold``.

Cells are indexed ``(i, j)`` = (row, column), like the mask. Pixel coordinates ``(u, v)`` are
continuous (u along columns, v along rows): pixel ``mask[r, c]`` covers ``u in [c, c + 1)``,
``v in [r, r + 1)``, as in :mod:`manipipe.core.camera`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from manipipe.core.errors import InvalidInputError
from manipipe.core.validation import binary_mask, finite_array, finite_float, integer

__all__ = [
    "cell_bounds",
    "cell_center",
    "cell_from_index",
    "cell_index",
    "cell_of_pixel",
    "grid_edges",
    "key_point_in_cell",
    "spatial_grid",
]

DEFAULT_ROWS = 10
DEFAULT_COLS = 16


def _check_grid_size(height: int, width: int, rows: int, cols: int) -> tuple[int, int, int, int]:
    h = integer("height", height, minimum=1)
    w = integer("width", width, minimum=1)
    r = integer("rows", rows, minimum=1)
    c = integer("cols", cols, minimum=1)
    if r > h:
        raise InvalidInputError(f"rows: expected at most the image height {h} (1+ pixel per cell), got {r}")
    if c > w:
        raise InvalidInputError(f"cols: expected at most the image width {w} (1+ pixel per cell), got {c}")
    return h, w, r, c


def _edges(size: int, parts: int) -> NDArray[np.int64]:
    # floor(i * size / parts + 1/2) in exact integer arithmetic.
    i = np.arange(parts + 1, dtype=np.int64)
    return (2 * i * size + parts) // (2 * parts)


def grid_edges(
    *, height: int, width: int, rows: int = DEFAULT_ROWS, cols: int = DEFAULT_COLS
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Window edges of the grid.

    Returns:
        ``(row_edges, col_edges)``: int arrays of length ``rows + 1`` and ``cols + 1``; window
        ``(i, j)`` is ``mask[row_edges[i]:row_edges[i+1], col_edges[j]:col_edges[j+1]]``.
    """
    h, w, r, c = _check_grid_size(height, width, rows, cols)
    return _edges(h, r), _edges(w, c)


def spatial_grid(
    mask: ArrayLike, *, rows: int = DEFAULT_ROWS, cols: int = DEFAULT_COLS, threshold: float = 0.1
) -> NDArray[np.uint8]:
    """Reduce a binary mask to the spatial grid matrix M_g.

    Args:
        mask: (h, w) mask; bool, or numbers where every non-zero pixel counts as 1.
        rows: Number of grid rows (n_rows), at most h.
        cols: Number of grid columns (n_cols), at most w.
        threshold: g^Th in (0, 1]; a cell is 1 when its window mean is ``>= threshold``.

    Returns:
        (rows, cols) uint8 array of 0 and 1.

    Raises:
        InvalidInputError: On a non-2-D or non-finite mask, bad grid sizes or threshold.
    """
    binary = binary_mask("mask", mask).view(np.uint8)  # 0/1 bytes: summed below in int32, no int64 copy
    thr = finite_float("threshold", threshold)
    if not 0.0 < thr <= 1.0:
        raise InvalidInputError(f"threshold: expected a number in (0, 1], got {threshold!r}")
    row_edges, col_edges = grid_edges(height=binary.shape[0], width=binary.shape[1], rows=rows, cols=cols)
    row_sums = np.add.reduceat(binary, row_edges[:-1], axis=0, dtype=np.int32)
    sums = np.add.reduceat(row_sums, col_edges[:-1], axis=1)
    counts = np.outer(np.diff(row_edges), np.diff(col_edges))
    means = sums / counts
    return np.asarray(means >= thr, dtype=np.uint8)


def _check_cell(i: int, j: int, rows: int, cols: int) -> tuple[int, int]:
    return integer("i", i, minimum=0, below=rows), integer("j", j, minimum=0, below=cols)


def cell_bounds(
    i: int, j: int, *, height: int, width: int, rows: int = DEFAULT_ROWS, cols: int = DEFAULT_COLS
) -> tuple[int, int, int, int]:
    """Pixel window of cell ``(i, j)``.

    Returns:
        ``(v0, v1, u0, u1)``: the window is ``mask[v0:v1, u0:u1]`` (half-open ranges).
    """
    row_edges, col_edges = grid_edges(height=height, width=width, rows=rows, cols=cols)
    ii, jj = _check_cell(i, j, len(row_edges) - 1, len(col_edges) - 1)
    return int(row_edges[ii]), int(row_edges[ii + 1]), int(col_edges[jj]), int(col_edges[jj + 1])


def cell_center(
    i: int, j: int, *, height: int, width: int, rows: int = DEFAULT_ROWS, cols: int = DEFAULT_COLS
) -> tuple[float, float]:
    """Centre of cell ``(i, j)`` as continuous pixel coordinates ``(u, v)``.

    For a 600 x 960 image and the default 10 x 16 grid, cell (0, 0) spans pixels 0..59 in both
    directions and its centre is ``(30.0, 30.0)``.
    """
    v0, v1, u0, u1 = cell_bounds(i, j, height=height, width=width, rows=rows, cols=cols)
    return (u0 + u1) / 2.0, (v0 + v1) / 2.0


def cell_of_pixel(
    u: float, v: float, *, height: int, width: int, rows: int = DEFAULT_ROWS, cols: int = DEFAULT_COLS
) -> tuple[int, int]:
    """Cell ``(i, j)`` whose window contains the continuous pixel point ``(u, v)``.

    Points outside the image are clipped to the nearest border pixel first.
    """
    uu = finite_float("u", u)
    vv = finite_float("v", v)
    row_edges, col_edges = grid_edges(height=height, width=width, rows=rows, cols=cols)
    c = min(max(math.floor(uu), 0), int(col_edges[-1]) - 1)
    r = min(max(math.floor(vv), 0), int(row_edges[-1]) - 1)
    i = int(np.searchsorted(row_edges, r, side="right")) - 1
    j = int(np.searchsorted(col_edges, c, side="right")) - 1
    return i, j


def cell_index(i: int, j: int, cols: int) -> int:
    """Flat (row-major) action index ``a = i * cols + j`` of cell ``(i, j)``."""
    c = integer("cols", cols, minimum=1)
    return integer("i", i, minimum=0) * c + integer("j", j, minimum=0, below=c)


def cell_from_index(a: int, cols: int) -> tuple[int, int]:
    """Cell ``(i, j)`` of the flat row-major index ``a`` (inverse of :func:`cell_index`)."""
    c = integer("cols", cols, minimum=1)
    i, j = divmod(integer("a", a, minimum=0), c)
    return i, j


def key_point_in_cell(
    path: ArrayLike, i: int, j: int, *, height: int, width: int, rows: int = DEFAULT_ROWS, cols: int = DEFAULT_COLS
) -> int:
    """Index of the key point of ``path`` (pixels) inside cell ``(i, j)`` nearest the cell's centre.

    When no key point lies inside the cell, the key point nearest the centre overall (the grasp
    point of a cell the path only grazes).
    """
    points = finite_array("path", path, shape=(None, 2), min_rows=1)
    v0, v1, u0, u1 = cell_bounds(i, j, height=height, width=width, rows=rows, cols=cols)
    centre = np.asarray(cell_center(i, j, height=height, width=width, rows=rows, cols=cols), dtype=float)
    inside = np.flatnonzero((points[:, 0] >= u0) & (points[:, 0] < u1) & (points[:, 1] >= v0) & (points[:, 1] < v1))
    candidates = inside if inside.size else np.arange(len(points))
    distances = np.linalg.norm(points[candidates] - centre, axis=1)
    return int(candidates[int(np.argmin(distances))])
