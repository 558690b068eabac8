"""The base class of every component's parameters, and the rule both it and the spec's models keep."""

from __future__ import annotations

import types
import typing
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationInfo, field_validator


def spec_relative(path: str, info: ValidationInfo) -> Path:
    """``path`` as a file a spec names: a relative one starts from the spec file's folder.

    The folder comes from the validation context (``spec_dir``, set by :func:`~manipipe.core.spec.resolve_spec`
    for a spec read from a file); without one (a spec given as text) it starts from the working directory.
    """
    given = Path(path).expanduser()
    base = (info.context or {}).get("spec_dir") if isinstance(info.context, dict) else None
    return given if given.is_absolute() or base is None else Path(base) / given


def _wants_integer(annotation: Any) -> bool:
    """Whether a field of ``annotation`` holds integers (``int``, ``int | None``, ``list[int]``, ...), not booleans."""
    if annotation is bool:
        return False
    if annotation is int:
        return True
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _wants_integer(typing.get_args(annotation)[0])
    args = typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        return bool not in args and any(_wants_integer(a) for a in args)
    if origin in (list, tuple, set, frozenset):
        return bool(args) and all(_wants_integer(a) for a in args if a is not Ellipsis)
    return False


def _holds_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return True
    return isinstance(value, (list, tuple)) and any(isinstance(v, bool) for v in value)


class NoBooleanCounts(BaseModel):
    """A model whose integer fields refuse ``true``/``false`` (pydantic would read them as 1 and 0)."""

    @field_validator("*", mode="before")
    @classmethod
    def _no_boolean_for_an_integer(cls, value: Any, info: ValidationInfo) -> Any:
        if info.field_name is not None and _holds_bool(value):
            field = cls.model_fields.get(info.field_name)
            if field is not None and _wants_integer(field.annotation):
                raise ValueError(f"expects an integer, got a boolean ({str(value).lower()})")
        return value


class ComponentConfig(NoBooleanCounts):
    """Parameters of one component, validated by pydantic.

    Unknown keys are refused (``extra="forbid"``), NaN and infinities are refused where a number is
    expected, ``true``/``false`` where an integer is, and a config is immutable once built. Subclasses
    add fields with defaults, so that ``Config()`` is always a valid, documented starting point.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, validate_default=True)
