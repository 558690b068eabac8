"""The guided filter's per-pixel arithmetic compiled by Numba: its coefficients, and their use at the frame's size.

Done with NumPy, the 3x3 solve of every coarse pixel is some forty array calls, and bringing four
coefficient planes to the frame's size to form ``a . I + b`` some ten full-frame passes (together about
15 ms at 960x600 beside the network); compiled, the solve is one pass over the coarse pixels and the
application one pass that reads the frame's colour only where it can decide the pixel. The
compiled code is cached on disk (``cache=True``): the first call in a fresh environment compiles it.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["linear_coefficients", "mask_from_coefficients"]


@njit(cache=True, nogil=True)
def linear_coefficients(means: NDArray[np.float32], eps: float) -> NDArray[np.float32]:
    """Each window's ``a`` (3) and ``b`` of ``p = a . I + b`` from its box means, ``(4, h, w)``.

    ``means`` is ``(13, h, w)``: the means of ``I_r, I_g, I_b, p``, of ``I_r p, I_g p, I_b p`` and of
    ``I_r I_r, I_r I_g, I_r I_b, I_g I_g, I_g I_b, I_b I_b``. ``a = (Sigma + eps 1)^-1 cov(I, p)``, the
    symmetric 3x3 covariance inverted by its cofactors, ``b = mean(p) - a . mean(I)``.
    """
    height, width = means.shape[1], means.shape[2]
    out = np.empty((4, height, width), dtype=np.float32)
    for y in range(height):
        for x in range(width):
            mr, mg, mb, mp = means[0, y, x], means[1, y, x], means[2, y, x], means[3, y, x]
            cr = means[4, y, x] - mr * mp
            cg = means[5, y, x] - mg * mp
            cb = means[6, y, x] - mb * mp
            rr = means[7, y, x] - mr * mr + eps
            rg = means[8, y, x] - mr * mg
            rb = means[9, y, x] - mr * mb
            gg = means[10, y, x] - mg * mg + eps
            gb = means[11, y, x] - mg * mb
            bb = means[12, y, x] - mb * mb + eps
            c00, c01, c02 = gg * bb - gb * gb, gb * rb - rg * bb, rg * gb - gg * rb
            c11, c12, c22 = rr * bb - rb * rb, rb * rg - rr * gb, rr * gg - rg * rg
            det = rr * c00 + rg * c01 + rb * c02
            ar = (c00 * cr + c01 * cg + c02 * cb) / det
            ag = (c01 * cr + c11 * cg + c12 * cb) / det
            ab = (c02 * cr + c12 * cg + c22 * cb) / det
            out[0, y, x] = ar
            out[1, y, x] = ag
            out[2, y, x] = ab
            out[3, y, x] = mp - ar * mr - ag * mg - ab * mb
    return out


@njit(cache=True, nogil=True)
def mask_from_coefficients(rgb: NDArray[np.uint8], coefficients: NDArray[np.float32], rows: NDArray[np.int32],
                           row_weights: NDArray[np.float32], cols: NDArray[np.int32],
                           col_weights: NDArray[np.float32], level: float) -> NDArray[np.bool_]:
    """``a . I + b > level`` at every pixel of ``rgb`` ``(H, W, 3)`` from the coarse ``coefficients`` ``(4, h, w)``.

    ``coefficients`` holds ``a_r, a_g, a_b`` (per 8-bit level) and ``b``; frame row ``y`` interpolates coarse
    rows ``rows[y]`` and ``rows[y] + 1`` with weights ``row_weights[y]`` and ``1 - row_weights[y]`` (columns
    alike). Since ``q`` is a convex combination of the four coarse pixels' ``a . I + b`` and the colour lies
    in ``[0, 255]``, the frame pixels between four coarse pixels whose largest possible ``q`` is at most
    ``level`` are out, and those whose smallest possible ``q`` exceeds it are in, without reading the frame.
    """
    height, width = rgb.shape[0], rgb.shape[1]
    coarse_h, coarse_w = coefficients.shape[1], coefficients.shape[2]
    threshold = np.float32(level)
    one = np.float32(1.0)
    highest = np.empty((coarse_h, coarse_w), dtype=np.float32)
    lowest = np.empty((coarse_h, coarse_w), dtype=np.float32)
    for r in range(coarse_h):
        for c in range(coarse_w):
            up = down = coefficients[3, r, c]
            for k in range(3):
                a = coefficients[k, r, c] * np.float32(255.0)
                if a > 0:
                    up += a
                else:
                    down += a
            highest[r, c], lowest[r, c] = up, down
    out = np.empty((height, width), dtype=np.bool_)
    # The frame rows (columns) whose lower coarse neighbour is r (c) are one run, since the taps only grow.
    row_start = np.searchsorted(rows, np.arange(coarse_h + 1))
    col_start = np.searchsorted(cols, np.arange(coarse_w + 1))
    for r0 in range(coarse_h):
        y_from, y_to = row_start[r0], row_start[r0 + 1]
        if y_from == y_to:
            continue
        r1 = min(r0 + 1, coarse_h - 1)
        for c0 in range(coarse_w):
            x_from, x_to = col_start[c0], col_start[c0 + 1]
            if x_from == x_to:
                continue
            c1 = min(c0 + 1, coarse_w - 1)
            b00, b01 = coefficients[3, r0, c0], coefficients[3, r0, c1]
            b10, b11 = coefficients[3, r1, c0], coefficients[3, r1, c1]
            most = max(max(highest[r0, c0], highest[r0, c1]), max(highest[r1, c0], highest[r1, c1]))
            least = min(min(lowest[r0, c0], lowest[r0, c1]), min(lowest[r1, c0], lowest[r1, c1]))
            if most <= threshold or least > threshold:
                inside = least > threshold
                for y in range(y_from, y_to):
                    for x in range(x_from, x_to):
                        out[y, x] = inside
                continue
            for y in range(y_from, y_to):
                wy = row_weights[y]
                for x in range(x_from, x_to):
                    wx = col_weights[x]
                    w00, w01 = wy * wx, wy * (one - wx)
                    w10, w11 = (one - wy) * wx, (one - wy) * (one - wx)
                    q = w00 * b00 + w01 * b01 + w10 * b10 + w11 * b11
                    for c in range(3):
                        a = (w00 * coefficients[c, r0, c0] + w01 * coefficients[c, r0, c1]
                             + w10 * coefficients[c, r1, c0] + w11 * coefficients[c, r1, c1])
                        q += a * np.float32(rgb[y, x, c])
                    out[y, x] = q > threshold
    return out
