"""The base class every pipeline component derives from."""

from __future__ import annotations

import abc
from collections.abc import Mapping
from typing import Any, ClassVar, Self

from pydantic import ValidationError

from ..config import ComponentConfig
from ..errors import InputError


def format_validation_error(error: ValidationError, *, prefix: str) -> str:
    """One line per pydantic problem: ``prefix.field: message``."""
    lines = []
    for item in error.errors():
        where = ".".join(str(p) for p in item["loc"])
        lines.append(f"{prefix}.{where}: {item['msg']}" if where else f"{prefix}: {item['msg']}")
    return "\n".join(lines)


class Component(abc.ABC):  # noqa: B024 - an ABC without abstract methods of its own, on purpose
    """A named, configurable pipeline stage.

    Subclasses set ``role`` (the spec section kind it fills) and ``Config`` (a
    :class:`~manipipe.core.config.ComponentConfig` subclass). The constructor takes a ``Config``
    instance or a mapping of params, validated against ``Config``.
    """

    role: ClassVar[str] = "component"
    Config: ClassVar[type[ComponentConfig]] = ComponentConfig
    contract_xfail: ClassVar[Mapping[str, str]] = {}
    """Contract checks this class is known to fail: check function name -> why (empty: none).

    The contract-test kit marks them as strict expected failures (``pytest.mark.xfail``) and
    ``check_component`` does not count them; a declared check that passes is a failure, so that the
    declaration is removed once the component is fixed.
    """

    def __init__(self, config: ComponentConfig | Mapping[str, Any] | None = None) -> None:
        self.config: ComponentConfig = self.coerce_config(config)
        self.registry_name: str = type(self).__name__
        self._closed = False

    @classmethod
    def coerce_config(cls, config: ComponentConfig | Mapping[str, Any] | None) -> ComponentConfig:
        """Validate ``config`` against ``cls.Config``, raising :class:`InputError` with one line per problem."""
        if config is None:
            config = {}
        if isinstance(config, cls.Config):
            return config
        if isinstance(config, ComponentConfig):
            raise InputError(
                f"{cls.__name__} takes a {cls.Config.__name__}, got a {type(config).__name__}"
            )
        if not isinstance(config, Mapping):
            raise InputError(f"{cls.__name__} params must be a mapping, got {type(config).__name__}")
        try:
            return cls.Config.model_validate(dict(config))
        except ValidationError as error:
            raise InputError(format_validation_error(error, prefix=f"{cls.__name__} params")) from None

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has been called."""
        return self._closed

    def close(self) -> None:
        """Release resources (engines, renderers, files); calling it again does nothing."""
        if not self._closed:
            self._closed = True
            self._close()

    def _close(self) -> None:  # noqa: B027 - optional hook
        """Release resources; override when the component holds any."""

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.config!r})"
