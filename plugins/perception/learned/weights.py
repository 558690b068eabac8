"""Weights files of the learned rope perception: the network's state, its architecture and the recipe that made it.

A weights file is a :func:`manipipe.core.checkpoints.write_checkpoint` payload (tensors and plain
values only, read with ``torch.load(weights_only=True)``, written atomically)::

    {"kind": "segmentation" | "endpoints" | "rope", "widths": [...], "input_size": [W, H],
     "state": the network's state dict, "recipe": {...}, "training": {"steps": ..., "final_loss": ...}}

A ``rope`` file holds a :class:`~.networks.RopeNet` (both heads): it serves a component that needs
``segmentation`` weights and one that needs ``endpoints`` weights. Reading anything else (a missing
file, another kind, a state that does not fit the architecture) raises
:class:`~manipipe.core.errors.InputError` with one line naming the file.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from manipipe.core.checkpoints import read_checkpoint, write_checkpoint
from manipipe.core.errors import InputError

from .networks import RopeNet, RopeNetwork, endpoint_net, for_inference, segmentation_net

__all__ = ["KINDS", "LoadedWeights", "build_network", "load_weights", "save_weights"]

KINDS = ("segmentation", "endpoints", "rope")


def build_network(kind: str, widths: list[int]) -> RopeNetwork:
    """An untrained network of ``kind`` (``segmentation``, ``endpoints`` or ``rope``: both in one)."""
    if kind == "rope":
        return RopeNet(widths)
    return segmentation_net(widths) if kind == "segmentation" else endpoint_net(widths)


class LoadedWeights:
    """A network read from a weights file, in eval mode, with what the file says about it."""

    def __init__(self, network: RopeNetwork, kind: str, input_size: tuple[int, int], recipe: Mapping[str, Any],
                 training: Mapping[str, Any]) -> None:
        self.network = network
        self.inference_network = for_inference(network)
        """The network as :func:`.networks.for_inference` makes it: what images are run through."""
        self.kind = kind
        self.input_size = input_size
        self.recipe = dict(recipe)
        self.training = dict(training)
        self.last: tuple[NDArray[np.uint8], dict[str, NDArray[np.float32]]] | None = None
        """A copy of the last image and the network's outputs on it (see ``inference.network_output``)."""


def save_weights(path: Path, network: RopeNetwork, *, kind: str, input_size: tuple[int, int], recipe: Mapping[str, Any],
                 training: Mapping[str, Any]) -> Path:
    """Write the trained ``network`` to ``path`` atomically."""
    return write_checkpoint(path, {"kind": kind, "widths": list(network.widths), "input_size": list(input_size),
                                   "state": network.state_dict(), "recipe": dict(recipe),
                                   "training": dict(training)})


def load_weights(path: Path, *, kind: str | None) -> LoadedWeights:
    """Read a weights file for ``kind`` (a ``rope`` file serves both; None: any kind).

    Raises:
        InputError: one line naming the file, on anything but such a file.
    """
    payload = read_checkpoint(Path(path), what="weights file", remedy="train them again with `manipipe "
                              "perception-train RECIPE --out DIR` or use 'shipped'")
    found = payload.get("kind")
    if found not in KINDS:
        raise InputError(f"{path}: not a rope-perception weights file (no kind {' or '.join(KINDS)})")
    if kind is not None and found not in (kind, "rope"):
        raise InputError(f"{path}: holds {found} weights, this component needs {kind} weights")
    try:
        widths = [int(w) for w in payload["widths"]]
        width, height = (int(s) for s in payload["input_size"])
        network = build_network(found, widths)
        network.load_state_dict(payload["state"])
    except (KeyError, TypeError, ValueError, RuntimeError) as error:
        first = (str(error).strip().splitlines() or [type(error).__name__])[0]
        raise InputError(f"{path}: the weights do not fit the network ({first[:160]})") from None
    if width % network.multiple or height % network.multiple:
        raise InputError(f"{path}: input size {width}x{height} is not a multiple of {network.multiple}")
    network.eval()
    return LoadedWeights(network, found, (width, height), payload.get("recipe", {}), payload.get("training", {}))
