"""Running a trained rope network on a camera image: fit the image to the network's input, map the output back."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import torch
from numpy.typing import NDArray

from manipipe.core.errors import InputError

from .networks import heads
from .training import fit_image, fit_matrix, opencv_matrix
from .weights import LoadedWeights, load_weights

__all__ = ["SHIPPED", "network_output", "opencv_matrix", "resolve_weights", "to_frame"]

SHIPPED = Path(__file__).resolve().parent / "weights"
"""Where the package's trained weights and their recipes are: ``rope.ckpt`` (both heads, from ``rope.yaml``)."""


def resolve_weights(path: str, kind: str) -> LoadedWeights:
    """The weights at ``path`` for ``kind`` ("" or ``shipped``: the package's ``weights/rope.ckpt``), loaded.

    The same file (same path, size and modification time) is read once and shared, so a segmenter
    and a detector on one ``rope`` file run its network once per image (:func:`network_output`).

    Raises:
        InputError: one line naming the file (missing, unreadable, of another kind, not fitting the network).
    """
    target = SHIPPED / "rope.ckpt" if path in ("", "shipped") else Path(path).expanduser()
    if not target.is_file():
        raise InputError(f"{target}: no {kind} weights here (train them with `manipipe perception-train "
                         f"{SHIPPED / 'rope.yaml'}`)")
    stat = target.stat()
    loaded = _load(str(target.resolve()), stat.st_size, stat.st_mtime_ns)
    if loaded.kind not in (kind, "rope"):
        raise InputError(f"{target}: holds {loaded.kind} weights, this component needs {kind} weights")
    return loaded


@lru_cache(maxsize=8)
def _load(path: str, size: int, mtime_ns: int) -> LoadedWeights:
    return load_weights(Path(path), kind=None)


@torch.no_grad()
def network_output(weights: LoadedWeights, rgb: NDArray[np.uint8],
                   head: str) -> tuple[NDArray[np.float32], NDArray[np.float64]]:
    """The network's ``head`` output ``(C, h, w)`` on ``rgb`` fitted to its input size, and the frame-to-input map.

    ``head``: ``segmentation`` or ``endpoints``. The last image's outputs are kept with a copy of it (a
    comparison of the pixels is a tenth of a digest's cost), so asking for the other head of a two-headed
    network on the same image runs nothing.
    """
    height, width = rgb.shape[:2]
    matrix = fit_matrix((width, height), weights.input_size, zoom=1.0, flip_u=False, flip_v=False)
    last = weights.last
    if last is None or last[0].shape != rgb.shape or not np.array_equal(last[0], rgb):
        fitted = fit_image(np.ascontiguousarray(rgb), matrix, weights.input_size,
                           str(weights.recipe.get("fit", "sampled")))  # as the weights were trained
        tensor = torch.from_numpy(np.ascontiguousarray(fitted)).permute(2, 0, 1)[None].float() / 255.0
        outputs = {name: np.ascontiguousarray(value[0].numpy(), dtype=np.float32)
                   for name, value in heads(weights.inference_network, tensor).items()}
        last = weights.last = (np.array(rgb, dtype=np.uint8, copy=True), outputs)
    outputs = last[1]
    if head not in outputs:
        raise InputError(f"the {weights.kind} network has no {head} output")
    return outputs[head], matrix


def to_frame(matrix: NDArray[np.float64], points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Input-pixel points mapped back to the frame (the inverse of the frame-to-input map)."""
    linear, shift = matrix[:, :2], matrix[:, 2]
    return np.asarray((np.asarray(points, dtype=np.float64) - shift) @ np.linalg.inv(linear).T, dtype=np.float64)
