"""The learned rope perception (issue 15): a cable-mask segmenter and an end-point detector in plain torch.

Trained from scratch on simulator renders that label themselves (:mod:`.dataset`, written by
``manipipe perception-data``), with the recipe that reproduces them (:mod:`.training`, run by
``manipipe perception-train``). This module imports nothing heavy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipipe.registry.hookspecs import hookimpl

if TYPE_CHECKING:
    from manipipe.registry.components import ComponentRegistry

__all__ = ["manipipe_register"]


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Register the ``perception-train`` command."""
    registry.add_command("perception-train", module="manipipe.plugins.perception.learned.cli",
                         help="train the rope segmenter or end-point detector from a recipe (checkpointed, resumable)")
