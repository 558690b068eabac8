"""The base class of every component's parameters, and the rule both it and the spec's models keep."""

from __future__ import annotations

import types
import typing
from collections.abc import Mapping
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


NUMBER_TYPES: dict[type, str] = {int: "an integer", float: "a number"}
"""The number types a field can expect, and how a message names each."""


def _strip(annotation: Any) -> Any:
    while typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    return annotation


def _union_args(annotation: Any) -> tuple[Any, ...] | None:
    """The alternatives of a union (``None`` left out), or None when ``annotation`` is no union."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return tuple(_strip(a) for a in typing.get_args(annotation) if a is not type(None))
    return None


def _number_kind(annotation: Any) -> str | None:
    """How a message names the number ``annotation`` expects ("an integer", "a number"), or None if it is none."""
    annotation = _strip(annotation)
    if annotation is int or annotation is float:
        return NUMBER_TYPES[annotation]
    args = _union_args(annotation)
    if args and all(a is int or a is float for a in args):
        return "an integer" if all(a is int for a in args) else "a number"
    return None


def _refuses_bool(annotation: Any) -> str | None:
    """The number kind of a field that takes a number but no boolean (a union with other choices too), else None."""
    annotation = _strip(annotation)
    kind = _number_kind(annotation)
    if kind is not None:
        return kind
    args = _union_args(annotation)
    if args and bool not in args and any(a is int or a is float for a in args):
        return "a number" if float in args else "an integer"
    return None


def _shown(value: Any) -> str:
    text = json_like(value)
    return text if len(text) <= 40 else text[:37] + "..."


def json_like(value: Any) -> str:
    """``value`` written as YAML/JSON would write it (``true``, ``null``, ``'3'``), for messages."""
    if isinstance(value, bool):
        return str(value).lower()
    if value is None:
        return "null"
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(json_like(v) for v in value) + "]"
    return str(value)


def _scalar_problem(annotation: Any, value: Any) -> str | None:
    """Why a boolean or a string ``value`` cannot be the number ``annotation`` expects (None when it can)."""
    if isinstance(value, bool):
        kind = _refuses_bool(annotation)
        return f"expects {kind}, got a boolean ({json_like(value)})" if kind else None
    if isinstance(value, str) and _numeric(value):  # other strings: pydantic says they are no valid number
        kind = _number_kind(annotation)
        return f"expects {kind}, got a string ({_shown(value)})" if kind else None
    return None


def _numeric(text: str) -> bool:
    """Whether pydantic would read ``text`` as a number (``"3"``, ``" 2.5 "``, ``"1e3"``)."""
    try:
        float(text)
    except ValueError:
        return False
    return True


_UNQUOTE = "; write numbers without quotes"


def _item_type(annotation: Any) -> Any:
    """The item type of a homogeneous list/set/tuple annotation (``list[int]``, ``tuple[float, ...]``), else None."""
    annotation = _strip(annotation)
    args = _union_args(annotation)
    if args is not None:
        containers = [a for a in args if typing.get_origin(a) in (list, tuple, set, frozenset)]
        if len(containers) != 1:
            return None
        annotation = containers[0]
    origin = typing.get_origin(annotation)
    items = [a for a in typing.get_args(annotation) if a is not Ellipsis]
    if origin in (list, set, frozenset) and len(items) == 1:
        return items[0]
    if origin is tuple and items and all(_strip(a) == _strip(items[0]) for a in items):
        return items[0]
    return None


def field_value_problem(annotation: Any, value: Any) -> str | None:
    """Why ``value`` is no number where ``annotation`` expects one: a boolean, or a string (strict numbers).

    Lists of numbers are checked item by item (the message shows the whole list). Nested models are not
    looked into (see :func:`number_problems`).
    """
    problem = _scalar_problem(annotation, value)
    if problem is not None:
        return problem + (_UNQUOTE if isinstance(value, str) else "")
    item = _item_type(annotation)
    if item is not None and isinstance(value, (list, tuple)):
        for entry in value:
            inner = _scalar_problem(item, entry)
            if inner is not None:
                return f"{inner} in {_shown(list(value))}" + (_UNQUOTE if isinstance(entry, str) else "")
    return None


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    annotation = _strip(annotation)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    args = _union_args(annotation)
    if args:
        return [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
    return []


def number_problems(model: type[BaseModel], data: Any,
                    path: tuple[str | int, ...] = ()) -> list[tuple[tuple[str | int, ...], str]]:
    """Every boolean or string given for a number in ``data`` against ``model``, nested models and lists included.

    pydantic reads ``true`` as 1 and ``"3"`` as 3 unless a model refuses them; this finds them in any model
    (plain ``BaseModel`` sub-models of a config, a recipe's model) before it is validated.

    Returns:
        ``(path, message)`` per problem, ``path`` from ``data``'s root (keys as written, list indices as ints).
    """
    found: list[tuple[tuple[str | int, ...], str]] = []
    if not isinstance(data, Mapping):
        return found
    for name, info in model.model_fields.items():
        key = info.alias if isinstance(info.alias, str) and info.alias in data else name
        if key not in data:
            continue
        value, here = data[key], (*path, key)
        message = field_value_problem(info.annotation, value)
        if message is not None:
            found.append((here, message))
            continue
        found.extend(_nested_problems(info.annotation, value, here))
    return found


def _nested_problems(annotation: Any, value: Any,
                     path: tuple[str | int, ...]) -> list[tuple[tuple[str | int, ...], str]]:
    models = _models_in(annotation)
    if isinstance(value, Mapping) and len(models) == 1:
        return number_problems(models[0], value, path)
    annotation = _strip(annotation)
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    found: list[tuple[tuple[str | int, ...], str]] = []
    if origin in (dict, Mapping) and len(args) == 2 and isinstance(value, Mapping):
        for key, entry in value.items():
            message = field_value_problem(args[1], entry)
            if message is not None:
                found.append(((*path, key), message))
            else:
                found.extend(_nested_problems(args[1], entry, (*path, key)))
    item = _item_type(annotation)
    if item is not None and isinstance(value, list) and _models_in(item):
        for index, entry in enumerate(value):
            found.extend(_nested_problems(item, entry, (*path, index)))
    return found


class NoBooleanCounts(BaseModel):
    """A model whose number fields refuse ``true``/``false`` and quoted numbers (pydantic would read 1, 0 and 3).

    Each field is checked as given; :func:`number_problems` also looks into nested plain models.
    """

    @field_validator("*", mode="before")
    @classmethod
    def _no_boolean_for_an_integer(cls, value: Any, info: ValidationInfo) -> Any:
        if info.field_name is not None and isinstance(value, (bool, str, list, tuple)):
            field = cls.model_fields.get(info.field_name)
            if field is not None:
                message = field_value_problem(field.annotation, value)
                if message is not None:
                    raise ValueError(message)
        return value


class ComponentConfig(NoBooleanCounts):
    """Parameters of one component, validated by pydantic.

    Unknown keys are refused (``extra="forbid"``), NaN and infinities are refused where a number is
    expected, ``true``/``false`` where an integer is, and a config is immutable once built. Subclasses
    add fields with defaults, so that ``Config()`` is always a valid, documented starting point.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, validate_default=True)
