"""Running a trained rope network on a camera image: fit the image to the network's input, map the output back."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch
from numpy.typing import NDArray

from manipipe.core.errors import InputError

from .training import fit_matrix, opencv_matrix
from .weights import LoadedWeights, load_weights

__all__ = ["SHIPPED", "network_output", "opencv_matrix", "resolve_weights", "to_frame"]

SHIPPED = Path(__file__).resolve().parent / "weights"
"""Where the package's trained weights and their recipes are."""


def resolve_weights(path: str, kind: str) -> LoadedWeights:
    """The weights at ``path`` ("" or ``shipped``: the package's ``weights/<kind>.ckpt``), loaded for ``kind``.

    Raises:
        InputError: one line naming the file (missing, unreadable, of another kind, not fitting the network).
    """
    target = SHIPPED / f"{kind}.ckpt" if path in ("", "shipped") else Path(path).expanduser()
    if not target.is_file():
        raise InputError(f"{target}: no {kind} weights here (train them with `manipipe perception-train "
                         f"{SHIPPED / (kind + '.yaml')}`)")
    return load_weights(target, kind=kind)


@torch.no_grad()
def network_output(weights: LoadedWeights, rgb: NDArray[np.uint8]) -> tuple[NDArray[np.float32], NDArray[np.float64]]:
    """The network's output ``(C, h, w)`` on ``rgb`` fitted to its input size, and the frame-to-input map (2x3)."""
    height, width = rgb.shape[:2]
    matrix = fit_matrix((width, height), weights.input_size, zoom=1.0, flip_u=False, flip_v=False)
    fitted = cv2.warpAffine(np.ascontiguousarray(rgb), opencv_matrix(matrix), weights.input_size, flags=cv2.INTER_AREA,
                            borderMode=cv2.BORDER_REFLECT)
    tensor = torch.from_numpy(np.ascontiguousarray(fitted)).permute(2, 0, 1)[None].float() / 255.0
    output = weights.network(tensor)[0].numpy().astype(np.float32)
    return output, matrix


def to_frame(matrix: NDArray[np.float64], points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Input-pixel points mapped back to the frame (the inverse of the frame-to-input map)."""
    linear, shift = matrix[:, :2], matrix[:, 2]
    return np.asarray((np.asarray(points, dtype=np.float64) - shift) @ np.linalg.inv(linear).T, dtype=np.float64)

