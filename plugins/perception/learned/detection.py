"""The CenterNet-style end-point head: its training targets, its loss, and peak decoding with NMS.

An end point is a peak of a heatmap on a grid of ``stride`` x ``stride`` pixel cells: the target
is a Gaussian of ``sigma`` cells around each true end point (the larger where two overlap), the
loss the penalty-reduced focal loss of "Objects as Points" (Zhou et al. 2019, alpha 2, beta 4),
plus an L1 loss on the ``(du, dv)`` offset of the true point from its cell's centre, at that
cell only. Decoding keeps the cells that are the maximum of their 3x3 neighbourhood (the
detector's non-maximum suppression) above a score threshold, adds their offsets, and suppresses
any peak within ``min_distance_px`` of a stronger one.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from numpy.typing import NDArray
from torch.nn import functional

__all__ = ["decode_peaks", "endpoint_loss", "endpoint_targets"]


def endpoint_targets(points: Sequence[NDArray[np.float64]], *, cells: tuple[int, int], stride: int,
                     sigma: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Targets for a batch: heatmaps ``(N, 1, h, w)``, offsets ``(N, 2, h, w)`` and their mask ``(N, 1, h, w)``.

    Args:
        points: per image, ``(k, 2)`` end points ``(u, v)`` in input pixels (points outside are ignored).
        cells: ``(h, w)`` of the output grid.
        stride: pixels per cell.
        sigma: the Gaussian's standard deviation in cells.
    """
    h, w = cells
    heat = np.zeros((len(points), 1, h, w), dtype=np.float32)
    offset = np.zeros((len(points), 2, h, w), dtype=np.float32)
    where = np.zeros((len(points), 1, h, w), dtype=np.float32)
    rows, cols = np.mgrid[0:h, 0:w]
    for n, image_points in enumerate(points):
        for u, v in np.asarray(image_points, dtype=np.float64).reshape(-1, 2):
            cu, cv = u / stride, v / stride  # in cells; cell (r, c) spans [c, c + 1) x [r, r + 1)
            col, row = int(np.floor(cu)), int(np.floor(cv))
            if not (0 <= col < w and 0 <= row < h):
                continue
            gauss = np.exp(-((cols + 0.5 - cu) ** 2 + (rows + 0.5 - cv) ** 2) / (2.0 * sigma ** 2))
            heat[n, 0] = np.maximum(heat[n, 0], gauss)
            heat[n, 0, row, col] = 1.0
            offset[n, :, row, col] = (cu - col - 0.5, cv - row - 0.5)
            where[n, 0, row, col] = 1.0
    return torch.from_numpy(heat), torch.from_numpy(offset), torch.from_numpy(where)


def endpoint_loss(output: torch.Tensor, heat: torch.Tensor, offset: torch.Tensor, where: torch.Tensor, *,
                  offset_weight: float = 1.0) -> torch.Tensor:
    """The focal heatmap loss plus ``offset_weight`` x the L1 offset loss, each per true end point."""
    logits, predicted_offset = output[:, :1], output[:, 1:3]
    p = torch.sigmoid(logits).clamp(1e-4, 1.0 - 1e-4)
    positive = heat.eq(1.0).float()
    positive_loss = -torch.log(p) * (1.0 - p) ** 2 * positive
    negative_loss = -torch.log(1.0 - p) * p ** 2 * (1.0 - heat) ** 4 * (1.0 - positive)
    count = positive.sum().clamp(min=1.0)
    focal = (positive_loss.sum() + negative_loss.sum()) / count
    l1 = (functional.l1_loss(predicted_offset, offset, reduction="none") * where).sum() / count
    return focal + offset_weight * l1


def decode_peaks(output: torch.Tensor, *, stride: int, threshold: float, top_k: int,
                 min_distance_px: float) -> list[tuple[float, float, float]]:
    """The peaks ``(u, v, score)`` of one image's output ``(3, h, w)``, strongest first, in input pixels."""
    logits = output[:1].unsqueeze(0)
    scores = torch.sigmoid(logits)
    peaks = scores == functional.max_pool2d(scores, 3, stride=1, padding=1)
    scores = torch.where(peaks, scores, torch.zeros_like(scores))[0, 0]
    flat = scores.flatten()
    k = min(max(top_k * 4, top_k), flat.numel())
    values, indices = torch.topk(flat, k)
    w = scores.shape[1]
    found: list[tuple[float, float, float]] = []
    for value, index in zip(values.tolist(), indices.tolist(), strict=True):
        if value < threshold or len(found) >= top_k:
            break
        row, col = divmod(index, w)
        du, dv = float(output[1, row, col]), float(output[2, row, col])
        u, v = (col + 0.5 + du) * stride, (row + 0.5 + dv) * stride
        if all((u - pu) ** 2 + (v - pv) ** 2 >= min_distance_px ** 2 for pu, pv, _ in found):
            found.append((u, v, float(value)))
    return found
