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
import numbers

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError

__all__ = [
    "cell_bounds",
    "cell_center",
    "cell_from_index",
    "cell_index",
    "cell_of_pixel",
    "grid_edges",
    "spatial_grid",
]

DEFAULT_ROWS = 10
DEFAULT_COLS = 16


def _int(name: str, value: object, *, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or int(value) < minimum:
        raise InvalidInputError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


def _check_grid_size(height: int, width: int, rows: int, cols: int) -> tuple[int, int, int, int]:
    h = _int("height", height, minimum=1)
    w = _int("width", width, minimum=1)
    r = _int("rows", rows, minimum=1)
    c = _int("cols", cols, minimum=1)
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
    try:
        arr = np.asarray(mask)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError("mask: expected a 2-D array") from exc
    if arr.ndim != 2:
        raise InvalidInputError(f"mask: expected a 2-D (height, width) array, got shape {arr.shape}")
    if arr.dtype.kind not in "biuf":
        raise InvalidInputError(f"mask: expected a bool or numeric array, got dtype {arr.dtype}")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise InvalidInputError("mask: expected finite values, found NaN or infinity")
    if isinstance(threshold, bool) or not isinstance(threshold, numbers.Real):
        raise InvalidInputError(f"threshold: expected a number in (0, 1], got {threshold!r}")
    thr = float(threshold)
    if not (math.isfinite(thr) and 0.0 < thr <= 1.0):
        raise InvalidInputError(f"threshold: expected a number in (0, 1], got {threshold!r}")
    row_edges, col_edges = grid_edges(height=arr.shape[0], width=arr.shape[1], rows=rows, cols=cols)
    binary = (arr != 0).astype(np.int64)
    sums = np.add.reduceat(np.add.reduceat(binary, row_edges[:-1], axis=0), col_edges[:-1], axis=1)
    counts = np.outer(np.diff(row_edges), np.diff(col_edges))
    means = sums / counts
    return (means >= thr).astype(np.uint8)


def _check_cell(i: int, j: int, rows: int, cols: int) -> tuple[int, int]:
    ii = _int("i", i, minimum=0)
    jj = _int("j", j, minimum=0)
    if ii >= rows:
        raise InvalidInputError(f"i: expected a row index in [0, {rows}), got {ii}")
    if jj >= cols:
        raise InvalidInputError(f"j: expected a column index in [0, {cols}), got {jj}")
    return ii, jj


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
    for name, value in (("u", u), ("v", v)):
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)):
            raise InvalidInputError(f"{name}: expected a finite number, got {value!r}")
    row_edges, col_edges = grid_edges(height=height, width=width, rows=rows, cols=cols)
    c = min(max(math.floor(float(u)), 0), int(col_edges[-1]) - 1)
    r = min(max(math.floor(float(v)), 0), int(row_edges[-1]) - 1)
    i = int(np.searchsorted(row_edges, r, side="right")) - 1
    j = int(np.searchsorted(col_edges, c, side="right")) - 1
    return i, j


def cell_index(i: int, j: int, cols: int) -> int:
    """Flat (row-major) action index ``a = i * cols + j`` of cell ``(i, j)``."""
    c = _int("cols", cols, minimum=1)
    ii = _int("i", i, minimum=0)
    jj = _int("j", j, minimum=0)
    if jj >= c:
        raise InvalidInputError(f"j: expected a column index in [0, {c}), got {jj}")
    return ii * c + jj


def cell_from_index(a: int, cols: int) -> tuple[int, int]:
    """Cell ``(i, j)`` of the flat row-major index ``a`` (inverse of :func:`cell_index`)."""
    c = _int("cols", cols, minimum=1)
    aa = _int("a", a, minimum=0)
    i, j = divmod(aa, c)
    return i, j
