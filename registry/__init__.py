"""Plugin registry: pluggy hook specs, the plugin manager and the (kind, name) -> component table."""

from .components import KINDS, ComponentEntry, ComponentRegistry, Origin, did_you_mean
from .hookspecs import ENTRY_POINT_GROUP, hookimpl, hookspec
from .manager import LoadedPlugins, PluginFailure, get_plugins, get_registry, load_plugins

__all__ = [
    "ENTRY_POINT_GROUP",
    "KINDS",
    "ComponentEntry",
    "ComponentRegistry",
    "LoadedPlugins",
    "Origin",
    "PluginFailure",
    "did_you_mean",
    "get_plugins",
    "get_registry",
    "hookimpl",
    "hookspec",
    "load_plugins",
]
