"""The (kind, name) -> component table that plugins fill."""

from __future__ import annotations

import difflib
import importlib
import importlib.util
import inspect
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from pydantic import ValidationError

from manipipe.core.config import ComponentConfig, number_problems
from manipipe.core.errors import InputError, PluginError, UnknownPluginError
from manipipe.core.interfaces import ROLES, Component
from manipipe.core.interfaces.component import format_validation_error
from manipipe.core.yaml_loader import format_path

KINDS: tuple[str, ...] = tuple(ROLES)
"""Component kinds, one per role: the spec sections name components of these kinds."""


@dataclass(frozen=True)
class Origin:
    """Where a component comes from: the plugin (entry point) name and its distribution."""

    plugin: str
    distribution: str
    version: str
    builtin: bool

    def __str__(self) -> str:
        kind = "built-in" if self.builtin else "third-party"
        return f"{self.distribution} {self.version} ({kind}, plugin {self.plugin!r})"


@dataclass
class ComponentEntry:
    """One registered component.

    Attributes:
        kind: the role (``policy``, ``perception``, ...).
        name: the name specs use.
        factory: ``"module:attribute"`` of the component class (imported only when built) or the class.
        config: its params model (from a light module, so schemas need no heavy import).
        requires: importable modules it needs; missing ones make it unavailable.
        extra: the ``pip install manipipe[EXTRA]`` that provides ``requires``.
        description: one line for ``manipipe plugins``.
        contract_params: params used when the contract-test kit builds it (defaults otherwise).
        origin: the plugin that registered it.
        error: why it is unavailable (missing dependency, name clash), or None.
    """

    kind: str
    name: str
    factory: str | type[Component]
    config: type[ComponentConfig]
    requires: tuple[str, ...] = ()
    extra: str | None = None
    description: str = ""
    contract_params: Mapping[str, Any] = field(default_factory=dict)
    origin: Origin | None = None
    error: str | None = None

    @property
    def status(self) -> str:
        """``available``, ``unavailable`` (missing dependency) or ``conflict`` (name clash)."""
        if self.error is None:
            return "available"
        return "conflict" if self.error.startswith("name clash") else "unavailable"

    @property
    def available(self) -> bool:
        """Whether the component can be built."""
        return self.error is None

    def install_hint(self) -> str:
        """The pip command that provides the missing dependencies."""
        if self.extra:
            return f"pip install 'manipipe[{self.extra}]'"
        return "pip install " + " ".join(self.requires)

    def resolve(self) -> type[Component]:
        """Import and return the component class."""
        if not isinstance(self.factory, str):
            return self.factory
        module_name, _, attribute = self.factory.partition(":")
        try:
            module = importlib.import_module(module_name)
            cls = getattr(module, attribute)
        except (ImportError, AttributeError) as error:
            raise PluginError(f"{self.kind} {self.name!r}: cannot import {self.factory} ({error})") from error
        if not (inspect.isclass(cls) and issubclass(cls, ROLES[self.kind])):
            raise PluginError(
                f"{self.kind} {self.name!r}: {self.factory} is not a {ROLES[self.kind].__name__} subclass"
            )
        return cls


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` when a known name is close to ``name`` (ignoring case), else ``""``."""
    names = list(known)
    by_lower: dict[str, str] = {}
    for candidate in names:
        by_lower.setdefault(candidate.lower(), candidate)
    matches = difflib.get_close_matches(name.lower(), list(by_lower), n=1, cutoff=0.6)
    return f"; did you mean {by_lower[matches[0]]!r}?" if matches and by_lower[matches[0]] != name else ""


@dataclass(frozen=True)
class CommandEntry:
    """A ``manipipe`` subcommand a plugin provides (see :meth:`ComponentRegistry.add_command`)."""

    name: str
    module: str
    help: str
    origin: Origin | None = None


class ComponentRegistry:
    """All components the loaded plugins provide, by kind and name."""

    def __init__(self) -> None:
        self._entries: dict[tuple[str, str], ComponentEntry] = {}
        self._commands: dict[str, CommandEntry] = {}
        self._reproductions: dict[str, CommandEntry] = {}
        self._current_origin: Origin | None = None
        self.hidden: set[tuple[str, str]] = set()
        self.blocked_plugins: set[str] = set()
        """Plugins (entry-point names) left out by the block list: their components are not registered."""

    def add(
        self,
        kind: str,
        name: str,
        *,
        factory: str | type[Component],
        config: type[ComponentConfig],
        requires: Iterable[str] = (),
        extra: str | None = None,
        description: str = "",
        contract_params: Mapping[str, Any] | None = None,
    ) -> None:
        """Register a component; called from a plugin's ``manipipe_register`` hook."""
        if kind not in KINDS:
            raise PluginError(f"unknown component kind {kind!r}{did_you_mean(kind, KINDS)} known: {', '.join(KINDS)}")
        if not name.isidentifier():
            raise PluginError(f"component name {name!r} must be an identifier (letters, digits, '_')")
        if not (inspect.isclass(config) and issubclass(config, ComponentConfig)):
            raise PluginError(f"{kind} {name!r}: config must be a ComponentConfig subclass")
        entry = ComponentEntry(
            kind=kind,
            name=name,
            factory=factory,
            config=config,
            requires=tuple(requires),
            extra=extra,
            description=description,
            contract_params=dict(contract_params or {}),
            origin=self._current_origin,
        )
        missing = [module for module in entry.requires if importlib.util.find_spec(module) is None]
        if missing:
            entry.error = f"missing {', '.join(missing)}: {entry.install_hint()}"
        key = (kind, name)
        previous = self._entries.get(key)
        if previous is not None:
            message = f"name clash: {kind} {name!r} is registered by {previous.origin} and by {entry.origin}"
            previous.error = message
            entry.error = message
            self._entries[(kind, f"{name}@{entry.origin.plugin if entry.origin else '?'}")] = entry
            return
        self._entries[key] = entry

    def entries(self, kind: str | None = None) -> list[ComponentEntry]:
        """Registered entries (of ``kind``), sorted by kind then name, hidden ones left out."""
        rows = [
            e for k, e in self._entries.items() if (kind is None or e.kind == kind) and k not in self.hidden
        ]
        return sorted(rows, key=lambda e: (KINDS.index(e.kind), e.name, str(e.origin)))

    def names(self, kind: str) -> list[str]:
        """Names specs may use for ``kind``."""
        return sorted(name for (k, name) in self._entries if k == kind and (k, name) not in self.hidden
                      and "@" not in name)

    def get(self, kind: str, name: str) -> ComponentEntry:
        """The entry for ``(kind, name)``; an :class:`UnknownPluginError` names the valid choices."""
        if kind not in KINDS:
            raise UnknownPluginError(f"unknown component kind {kind!r}{did_you_mean(kind, KINDS)}")
        key = (kind, name)
        if key not in self._entries or key in self.hidden:
            known = self.names(kind)
            hint = did_you_mean(name, known)
            blocked = " (it is blocked)" if key in self.hidden else ""
            if not blocked and self.blocked_plugins:
                left_out = ", ".join(sorted(self.blocked_plugins))
                blocked = f" (plugin{'s' if len(self.blocked_plugins) > 1 else ''} left out: {left_out})"
            raise UnknownPluginError(
                f"no {kind} named {name!r}{blocked}{hint} known: {', '.join(known) or '(none)'}"
            )
        return self._entries[key]

    def validate_params(self, kind: str, name: str, params: Mapping[str, Any]) -> ComponentConfig:
        """Validate ``params`` with the component's ``Config`` (raises pydantic's ValidationError)."""
        return self.get(kind, name).config.model_validate(dict(params))

    def build(self, kind: str, name: str, params: Mapping[str, Any] | ComponentConfig | None = None,
              **context: Any) -> Component:
        """Build component ``name`` of ``kind`` with ``params`` and constructor keywords ``context``.

        Keywords the component's constructor does not accept are dropped, so the pipeline can offer
        the same context (``action_space``, ...) to every component.
        """
        entry = self.get(kind, name)
        if entry.error is not None:
            raise PluginError(f"{kind} {name!r} is unavailable: {entry.error}")
        cls = entry.resolve()
        if isinstance(params, ComponentConfig):
            config = params
        else:
            strict = number_problems(entry.config, dict(params or {}))
            if strict:  # true or "3" for a number, also inside nested plain models
                path, message = strict[0]
                raise InputError(f"{kind}.params.{format_path(path)}: {message}")
            try:
                config = entry.config.model_validate(dict(params or {}))
            except ValidationError as error:
                raise InputError(format_validation_error(error, prefix=f"{kind}.params")) from None
        accepted = inspect.signature(cls.__init__).parameters
        takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in accepted.values())
        kwargs = {k: v for k, v in context.items() if takes_any or k in accepted}
        component = cls(config, **kwargs)
        component.registry_name = name
        return component

    def _add_entry(self, table: dict[str, CommandEntry], what: str, name: str, module: str, help: str) -> None:
        """Put ``name`` in ``table`` (commands or reproductions), refusing a bad name or a clash."""
        if not name.replace("-", "_").isidentifier():
            raise PluginError(f"{what} name {name!r} must be letters, digits, '-' and '_'")
        if name in table:
            raise PluginError(f"name clash: {what} {name!r} is registered by {table[name].origin} "
                              f"and by {self._current_origin}")
        table[name] = CommandEntry(name=name, module=module, help=help, origin=self._current_origin)

    def add_command(self, name: str, *, module: str, help: str) -> None:
        """Register a ``manipipe NAME`` subcommand; called from a plugin's ``manipipe_register`` hook.

        ``module`` (imported when the command line is built, so keep it light: heavy imports inside
        ``run``) defines ``configure(parser: argparse.ArgumentParser) -> None`` (its arguments) and
        ``run(args: argparse.Namespace) -> int`` (its exit code; raise ``InputError`` for bad input).
        """
        self._add_entry(self._commands, "command", name, module, help)

    def commands(self) -> list[CommandEntry]:
        """The registered subcommands, by name."""
        return [self._commands[name] for name in sorted(self._commands)]

    def add_reproduction(self, name: str, *, module: str, help: str) -> None:
        """Register ``manipipe reproduce NAME``: a paper's evaluation run with one command (an application's).

        ``module`` defines ``configure(parser)`` and ``run(args) -> int`` as for :meth:`add_command`.
        """
        self._add_entry(self._reproductions, "reproduction", name, module, help)

    def reproductions(self) -> list[CommandEntry]:
        """The registered reproductions (``manipipe reproduce NAME``), by name."""
        return [self._reproductions[name] for name in sorted(self._reproductions)]

    def hide(self, kind: str, name: str) -> None:
        """Hide one component (the block list)."""
        self.hidden.add((kind, name))

    def set_origin(self, origin: Origin | None) -> None:
        """Attribute the following ``add`` calls to ``origin`` (used by the plugin manager)."""
        self._current_origin = origin


CallableHook = Callable[[ComponentRegistry], None]
