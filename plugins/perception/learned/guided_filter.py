"""Edge-aware upsampling of a coarse probability map with the full-resolution frame as the guide.

The rope network sees the frame at about a third of its size, so its mask, mapped back and cut at one
half, is blocky along a rope a dozen pixels wide, and a shadow or a highlight beside the rope moves the
cut by a pixel or two on each side. The guided filter (He, Sun and Tang, "Guided Image Filtering",
TPAMI 2013) fits, in every window of radius ``r``, the probability as a linear function of the colour
(``q = a . I + b``); the fast guided filter (He and Sun, 2015) fits those coefficients at the coarse
scale, upsamples them and applies them to the full-resolution colour, so the output's edges follow the
frame's edges at the frame's resolution. A window whose colour is flat gives ``a = 0`` and keeps the
coarse mean; ``eps`` is how much colour variance a window needs before its probability follows it.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["guided_mask", "working_scale"]


def working_scale(frame_size: tuple[int, int], network_size: tuple[int, int]) -> int:
    """The integer factor between a frame ``(W, H)`` and the network's input ``(W, H)`` (at least 1)."""
    return max(1, round(min(frame_size[0] / network_size[0], frame_size[1] / network_size[1])))


def _mean(image: NDArray[np.float32], radius: int) -> NDArray[np.float32]:
    """The box mean over a ``(2 radius + 1)`` square window (edges reflected)."""
    side = 2 * radius + 1
    return np.asarray(cv2.blur(image, (side, side), borderType=cv2.BORDER_REFLECT), dtype=np.float32)


def guided_mask(rgb: NDArray[np.uint8], probability: NDArray[np.float32], *, radius_px: float, eps: float,
                level: float) -> NDArray[np.bool_]:
    """Where the coarse ``probability`` map, filtered under the colour guide ``rgb`` at its size, exceeds ``level``.

    Args:
        rgb: the full-resolution frame, ``(H, W, 3)`` uint8.
        probability: the coarse map, ``(h, w)`` float32 in [0, 1], ``h = H / s`` and ``w = W / s`` for an
            integer scale ``s`` (each coarse pixel covering an ``s x s`` block of the frame).
        radius_px: the filter window's radius in frame pixels (at least one coarse pixel).
        eps: the regulariser of the colour covariance (colour in [0, 1]); larger keeps the coarse map.
        level: the probability above which a pixel is in the mask.

    Returns:
        The mask, ``(H, W)`` bool.
    """
    height, width = rgb.shape[:2]
    coarse_h, coarse_w = probability.shape
    scale = max(1.0, width / coarse_w)
    radius = max(1, round(radius_px / scale))
    small = cv2.resize(rgb, (coarse_w, coarse_h), interpolation=cv2.INTER_AREA)
    red, green, blue = (np.ascontiguousarray(small[..., c], dtype=np.float32) * np.float32(1.0 / 255.0)
                        for c in range(3))
    p = np.ascontiguousarray(probability, dtype=np.float32)
    moments = (red, green, blue, p, red * p, green * p, blue * p, red * red, red * green, red * blue,
               green * green, green * blue, blue * blue)
    from .guided_kernels import linear_coefficients, mask_from_coefficients  # Numba: compiled once, cached

    coefficients = linear_coefficients(np.stack([_mean(m, radius) for m in moments]), float(eps))
    # Each pixel's coefficients are the mean of those of the windows covering it (a divided by 255 for a
    # frame in 0..255); q = a . I + b > level at every frame pixel, the coefficients bilinearly interpolated.
    averaged = np.stack([_mean(np.ascontiguousarray(plane), radius) for plane in coefficients])
    averaged[:3] *= np.float32(1.0 / 255.0)
    rows, row_weights = _bilinear_taps(height, coarse_h)
    cols, col_weights = _bilinear_taps(width, coarse_w)
    return mask_from_coefficients(np.ascontiguousarray(rgb), averaged, rows, row_weights, cols, col_weights,
                                  float(level))


def _bilinear_taps(size: int, coarse: int) -> tuple[NDArray[np.int32], NDArray[np.float32]]:
    """For each of ``size`` frame pixels along an axis: its lower coarse neighbour and that one's weight.

    Pixel centres are matched (``cv2.resize``'s bilinear convention): frame pixel ``i`` sits at coarse
    coordinate ``(i + 0.5) coarse / size - 0.5``, clamped to the coarse map; the upper neighbour is the next
    one (the same at the last).
    """
    position = np.clip((np.arange(size, dtype=np.float64) + 0.5) * (coarse / size) - 0.5, 0.0, coarse - 1.0)
    lower = np.minimum(np.floor(position).astype(np.int32), max(coarse - 2, 0))
    return lower, (1.0 - (position - lower)).astype(np.float32)
