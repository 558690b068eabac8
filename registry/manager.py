"""Loading plugins through entry points with pluggy."""

from __future__ import annotations

import importlib.metadata as metadata
import logging
from collections.abc import Iterable
from dataclasses import dataclass, field
from types import ModuleType

import pluggy

from . import hookspecs
from .components import KINDS, ComponentRegistry, Origin

log = logging.getLogger(__name__)

BUILTIN_DISTRIBUTION = "manipipe"


@dataclass(frozen=True)
class PluginFailure:
    """A plugin that could not be loaded, with its error."""

    plugin: str
    distribution: str
    version: str
    error: str


@dataclass
class LoadedPlugins:
    """The outcome of loading plugins: the registry, the failures and what was blocked."""

    registry: ComponentRegistry
    failures: list[PluginFailure] = field(default_factory=list)
    blocked: tuple[str, ...] = ()
    manager: pluggy.PluginManager | None = None


def _parse_block(names: Iterable[str]) -> tuple[set[str], set[tuple[str, str]], set[str]]:
    """Split block-list items into plugin names, ``kind:name`` pairs and bare component names."""
    plugins: set[str] = set()
    pairs: set[tuple[str, str]] = set()
    bare: set[str] = set()
    for raw in names:
        item = raw.removeprefix("no:").strip()
        if ":" in item:
            kind, _, name = item.partition(":")
            if kind in KINDS:
                pairs.add((kind, name))
                continue
        plugins.add(item)
        bare.add(item)
    return plugins, pairs, bare


def load_plugins(*, block: Iterable[str] = (), extra_plugins: Iterable[tuple[str, ModuleType]] = ()) -> LoadedPlugins:
    """Load every plugin of entry-point group ``manipipe`` into a fresh registry.

    Args:
        block: names to leave out, like pytest's ``-p no:NAME``: a plugin (entry-point) name, a
            component name, or ``kind:name``. A leading ``no:`` is accepted.
        extra_plugins: ``(name, module)`` pairs registered as if they came from entry points
            (tests and embedding applications).

    A plugin that raises while importing or registering is recorded in ``failures`` with its error;
    the others load normally.
    """
    block = tuple(block)
    blocked_plugins, blocked_pairs, blocked_bare = _parse_block(block)
    manager = pluggy.PluginManager(hookspecs.PROJECT)
    manager.add_hookspecs(hookspecs)
    registry = ComponentRegistry()
    failures: list[PluginFailure] = []

    candidates: list[tuple[str, str, str, ModuleType | None, metadata.EntryPoint | None]] = []
    seen: set[tuple[str, str]] = set()
    for found in metadata.entry_points(group=hookspecs.ENTRY_POINT_GROUP):
        ep = found
        dist = ep.dist
        dist_name = dist.metadata["Name"] if dist is not None else "unknown"
        version = dist.version if dist is not None else "?"
        if (ep.name, ep.value) in seen:  # the same distribution found twice on sys.path
            continue
        seen.add((ep.name, ep.value))
        candidates.append((ep.name, dist_name, version, None, ep))
    for name, module in extra_plugins:
        candidates.append((name, getattr(module, "__name__", name), "local", module, None))

    for name, dist_name, version, given, entry_point in candidates:
        if name in blocked_plugins:
            manager.set_blocked(name)
            registry.blocked_plugins.add(name)
            continue
        origin = Origin(plugin=name, distribution=dist_name, version=version,
                        builtin=dist_name == BUILTIN_DISTRIBUTION)
        try:
            if given is not None:
                plugin: ModuleType = given
            else:
                assert entry_point is not None
                plugin = entry_point.load()
            manager.register(plugin, name=name)
        except Exception as error:
            failures.append(PluginFailure(name, dist_name, version, f"{type(error).__name__}: {error}"))
            log.warning("plugin %r (%s %s) failed to load: %s", name, dist_name, version, error)
            continue
        registry.set_origin(origin)
        try:
            hook = getattr(plugin, "manipipe_register", None)
            if hook is None:
                raise TypeError("it has no manipipe_register hook")
            hook(registry=registry)
        except Exception as error:
            failures.append(PluginFailure(name, dist_name, version, f"{type(error).__name__}: {error}"))
            log.warning("plugin %r failed to register: %s", name, error)
        finally:
            registry.set_origin(None)

    for entry in registry.entries():
        if (entry.kind, entry.name) in blocked_pairs or entry.name in blocked_bare:
            registry.hide(entry.kind, entry.name)
    return LoadedPlugins(registry=registry, failures=failures, blocked=block, manager=manager)


_CACHE: dict[tuple[str, ...], LoadedPlugins] = {}


def get_plugins(*, block: Iterable[str] = ()) -> LoadedPlugins:
    """The plugins loaded with block list ``block``, loaded once per process and list."""
    key = tuple(sorted(block))
    if key not in _CACHE:
        _CACHE[key] = load_plugins(block=key)
    return _CACHE[key]


def get_registry(*, block: Iterable[str] = ()) -> ComponentRegistry:
    """The component registry (see :func:`get_plugins`)."""
    return get_plugins(block=block).registry


def unknown_block_item(item: str) -> str | None:
    """Why block-list ``item`` names nothing installed (a message naming the choices), or None when it names something.

    A name is known when it is a plugin's entry-point name (one that failed to load included), a
    component's name, or ``kind:name`` of a component.
    """
    from .components import did_you_mean

    loaded = get_plugins()
    manager = loaded.manager
    plugins = {name for name, _ in manager.list_name_plugin()} if manager is not None else set()
    plugins |= {failure.plugin for failure in loaded.failures}
    entries = loaded.registry.entries()
    components = {entry.name.split("@")[0] for entry in entries}
    name = item.removeprefix("no:").strip()
    kind, colon, component = name.partition(":")
    if colon and kind in KINDS:
        known = sorted({entry.name.split("@")[0] for entry in entries if entry.kind == kind})
        if component in known:
            return None
        hint = did_you_mean(component, known) or ";"
        return f"no {kind} named {component!r} to leave out{hint} {kind} components: {', '.join(known) or '(none)'}"
    if name in plugins or name in components:
        return None
    choices = sorted(plugins | components)
    return (f"{name!r} names no installed plugin or component{did_you_mean(name, choices)}; plugins: "
            f"{', '.join(sorted(plugins))} (components: `manipipe plugins`; or kind:name)")

