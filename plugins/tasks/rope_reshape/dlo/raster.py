"""Rasterise a key-point path into a binary mask (a rope of given thickness)."""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from manipipe.core.validation import finite_float, integer

from .grid import spatial_grid
from .path import as_path

__all__ = ["COARSE_WIDTH", "coarse_grid", "rasterize_path", "rope_width_px"]

COARSE_WIDTH = 240
"""Predicted ropes are drawn on a copy of the image about this many pixels wide (by an integer factor; the image's
own size when smaller) before they are reduced to a grid: the grid's cells are tens of pixels wide."""


def rasterize_path(path_px: ArrayLike, *, width: int, height: int, thickness_px: float) -> NDArray[np.bool_]:
    """Mask of the pixels within ``thickness_px / 2`` of the polyline ``path_px``.

    Pixel ``mask[r, c]`` is tested at its centre ``(u, v) = (c + 0.5, r + 0.5)``; a pixel is set
    when the distance from its centre to the nearest segment is ``<= thickness_px / 2`` (round
    caps and joints). Points may lie outside the image. Work is done per segment on its bounding
    box, so cost scales with the rope area, not the image area.

    Args:
        path_px: (n, 2) key points in pixel coordinates (u, v), n >= 2.
        width: Image width in pixels.
        height: Image height in pixels.
        thickness_px: Rope thickness in pixels, > 0.

    Returns:
        (height, width) bool mask.
    """
    path = as_path(path_px, name="path_px")
    w = integer("width", width, minimum=1)
    h = integer("height", height, minimum=1)
    radius = finite_float("thickness_px", thickness_px, positive=True) / 2.0
    r2 = radius * radius
    mask = np.zeros((h, w), dtype=bool)
    for p, q in itertools.pairwise(path):
        lo = np.minimum(p, q) - radius
        hi = np.maximum(p, q) + radius
        # Pixel c has centre c + 0.5: candidates satisfy lo <= c + 0.5 <= hi.
        c0 = max(math.ceil(float(lo[0]) - 0.5), 0)
        c1 = min(math.floor(float(hi[0]) - 0.5), w - 1)
        r0 = max(math.ceil(float(lo[1]) - 0.5), 0)
        r1 = min(math.floor(float(hi[1]) - 0.5), h - 1)
        if c0 > c1 or r0 > r1:
            continue
        uu = np.arange(c0, c1 + 1, dtype=np.float64) + 0.5
        vv = np.arange(r0, r1 + 1, dtype=np.float64) + 0.5
        du = uu[None, :] - p[0]
        dv = vv[:, None] - p[1]
        d = q - p
        len2 = float(d[0] * d[0] + d[1] * d[1])
        if len2 > 0.0:
            t = np.clip((du * d[0] + dv * d[1]) / len2, 0.0, 1.0)
            ex = du - t * d[0]
            ey = dv - t * d[1]
        else:
            ex = np.broadcast_to(du, (len(vv), len(uu)))
            ey = np.broadcast_to(dv, (len(vv), len(uu)))
        mask[r0 : r1 + 1, c0 : c1 + 1] |= ex * ex + ey * ey <= r2
    return mask


def rope_width_px(mask: ArrayLike | None, path_px: ArrayLike | None, *, default: float = 3.0) -> float:
    """A rope's apparent width in pixels: its mask's area over its key-point path's length.

    Args:
        mask: the rope's binary mask (None when unknown).
        path_px: its ``(n, 2)`` key-point path in pixels (None or fewer than 2 points when unknown).
        default: the width returned when either is unknown or the path has no length.
    """
    if mask is None or path_px is None:
        return default
    path = np.asarray(path_px, dtype=np.float64)
    if path.ndim != 2 or len(path) < 2:
        return default
    length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    return float(np.count_nonzero(mask)) / length if length > 0 else default


def coarse_grid(path_px: ArrayLike, *, width: int, height: int, thickness_px: float, rows: int, cols: int,
                threshold: float) -> NDArray[np.uint8]:
    """The spatial grid of a rope drawn along ``path_px`` (full-image pixels), drawn at :data:`COARSE_WIDTH`.

    The image is reduced by the integer factor ``max(1, width // COARSE_WIDTH)``; the path and the
    thickness are scaled by it (the thickness to at least 1 px). What a drag model's predicted rope
    looks like on the grid, at a sixteenth of the full-size raster's cost on a 960-wide image.
    """
    scale = max(1, int(width) // COARSE_WIDTH)
    mask = rasterize_path(np.asarray(path_px, dtype=np.float64) / scale, width=max(1, int(width) // scale),
                          height=max(1, int(height) // scale), thickness_px=max(1.0, thickness_px / scale))
    return spatial_grid(mask, rows=rows, cols=cols, threshold=threshold)
