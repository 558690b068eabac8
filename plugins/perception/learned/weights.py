"""Weights files of the learned rope perception: the network's state, its architecture and the recipe that made it.

A weights file is a :func:`manipipe.core.checkpoints.write_checkpoint` payload (tensors and plain
values only, read with ``torch.load(weights_only=True)``, written atomically)::

    {"kind": "segmentation" | "endpoints", "widths": [...], "input_size": [W, H],
     "state": the network's state dict, "recipe": {...}, "training": {"steps": ..., "final_loss": ...}}

Reading anything else (a missing file, another kind, a state that does not fit the architecture)
raises :class:`~manipipe.core.errors.InputError` with one line naming the file.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from manipipe.core.checkpoints import read_checkpoint, write_checkpoint
from manipipe.core.errors import InputError

from .networks import UNet, endpoint_net, segmentation_net

__all__ = ["KINDS", "LoadedWeights", "build_network", "load_weights", "save_weights"]

KINDS = ("segmentation", "endpoints")


def build_network(kind: str, widths: list[int]) -> UNet:
    """An untrained network of ``kind`` (``segmentation`` or ``endpoints``)."""
    return segmentation_net(widths) if kind == "segmentation" else endpoint_net(widths)


class LoadedWeights:
    """A network read from a weights file, in eval mode, with what the file says about it."""

    def __init__(self, network: UNet, kind: str, input_size: tuple[int, int], recipe: Mapping[str, Any],
                 training: Mapping[str, Any]) -> None:
        self.network = network
        self.kind = kind
        self.input_size = input_size
        self.recipe = dict(recipe)
        self.training = dict(training)


def save_weights(path: Path, network: UNet, *, kind: str, input_size: tuple[int, int], recipe: Mapping[str, Any],
                 training: Mapping[str, Any]) -> Path:
    """Write the trained ``network`` to ``path`` atomically."""
    return write_checkpoint(path, {"kind": kind, "widths": list(network.widths), "input_size": list(input_size),
                                   "state": network.state_dict(), "recipe": dict(recipe),
                                   "training": dict(training)})


def load_weights(path: Path, *, kind: str) -> LoadedWeights:
    """Read a weights file of ``kind``; raises InputError (one line naming the file) on anything else."""
    payload = read_checkpoint(Path(path))
    found = payload.get("kind")
    if found not in KINDS:
        raise InputError(f"{path}: not a rope-perception weights file (no kind {' or '.join(KINDS)})")
    if found != kind:
        raise InputError(f"{path}: holds {found} weights, this component needs {kind} weights")
    try:
        widths = [int(w) for w in payload["widths"]]
        width, height = (int(s) for s in payload["input_size"])
        network = build_network(kind, widths)
        network.load_state_dict(payload["state"])
    except (KeyError, TypeError, ValueError, RuntimeError) as error:
        first = (str(error).strip().splitlines() or [type(error).__name__])[0]
        raise InputError(f"{path}: the weights do not fit the network ({first[:160]})") from None
    if width % network.multiple or height % network.multiple:
        raise InputError(f"{path}: input size {width}x{height} is not a multiple of {network.multiple}")
    network.eval()
    return LoadedWeights(network, kind, (width, height), payload.get("recipe", {}), payload.get("training", {}))
