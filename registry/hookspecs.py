"""The hooks a manipipe plugin implements."""

from __future__ import annotations

from typing import TYPE_CHECKING

import pluggy

if TYPE_CHECKING:
    from .components import ComponentRegistry

PROJECT = "manipipe"
ENTRY_POINT_GROUP = "manipipe"

hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


@hookspec
def manipipe_register(registry: ComponentRegistry) -> None:
    """Add this plugin's components to ``registry`` (one ``registry.add`` per component).

    The module implementing this hook must import nothing heavy (no mujoco, torch, ompl): pass the
    component class as a ``"module:attribute"`` string, resolved only when it is built.
    """
