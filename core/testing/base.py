"""What every contract check shares: the failure and skip exceptions, helpers, inputs, and the common checks.

A check is a function of a built component that returns when the component keeps the contract,
raises :class:`ContractViolationError` saying what is wrong and what to fix when it does not, and
raises :class:`SkipCheck` with the reason when it cannot apply to the component (a check never
passes silently because it had nothing to test). The role modules (``perception_checks``,
``representation_checks``, ...) import only this module; :mod:`.roles` collects them.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TypeVar

import numpy as np
from pydantic import ValidationError

from ..config import ComponentConfig
from ..errors import InputError
from ..interfaces import ROLES, Component
from ..spaces import DiscreteSpace
from .examples import ContractExamples, default_examples

__all__ = [
    "COMMON_CHECKS",
    "OWN_EXAMPLES_REMEDY",
    "Check",
    "ContractSkipWarning",
    "ContractViolationError",
    "SkipCheck",
    "as_role",
    "check_close_idempotent",
    "check_config_defaults_valid",
    "check_config_immutable",
    "check_config_rejects_unknown_keys",
    "check_config_round_trip",
    "check_has_docstring",
    "check_role_base_class",
    "defines_contract_examples",
    "examples_for",
    "fresh",
    "seeded_rng",
    "skip_if_generic_inputs_rejected",
]

Check = Callable[[Component], None]
"""A contract check: takes a built component, raises when it breaks (or cannot check) one property."""


class ContractViolationError(AssertionError):
    """A component breaks its role's contract; the message says how to fix it."""


class SkipCheck(Exception):  # noqa: N818 - named like pytest's skip, which it becomes
    """A check cannot apply to this component; ``reason`` says why (and, where it can, what would make it apply).

    :func:`~manipipe.core.testing.parametrize_with_checks` turns it into ``pytest.skip(reason)``;
    :func:`~manipipe.core.testing.check_component` collects the skips into one
    :class:`ContractSkipWarning`.
    """

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class ContractSkipWarning(UserWarning):
    """Some contract checks were skipped for a component (like scikit-learn's ``SkipTestWarning``)."""


def _fail(component: Component, message: str) -> None:
    """Raise :class:`ContractViolationError` with ``message``, prefixed by the component's class name."""
    raise ContractViolationError(f"{type(component).__name__}: {message}")


def _expect_input_error(component: Component, what: str, call: Callable[[], object]) -> None:
    """Fail unless ``call()`` raises an :class:`InputError` (``what`` names the bad input in the message)."""
    try:
        call()
    except InputError:
        return
    _fail(component, f"{what} did not raise an InputError")


RoleT = TypeVar("RoleT", bound=Component)


def as_role(component: Component, role: type[RoleT], *, copy: bool = False) -> RoleT:
    """``component`` as an instance of its role's base class (a fresh copy with ``copy``), else a failure.

    Every role module's checks start with it: a component given to another role's check fails
    with a message naming the class it needs, instead of passing silently.
    """
    if not isinstance(component, role):
        _fail(component, f"a {role.role} check needs a {role.__name__}, got {type(component).__name__}")
    checked = fresh(component) if copy else component
    assert isinstance(checked, role)
    return checked


def fresh(component: Component) -> Component:
    """A new instance of ``component``'s class with the same config and constructor keywords."""
    cls = type(component)
    params = inspect.signature(cls.__init__).parameters
    kwargs = {name: getattr(component, name) for name, p in params.items()
              if p.kind is inspect.Parameter.KEYWORD_ONLY and hasattr(component, name)}
    clone = cls(component.config, **kwargs)
    clone.registry_name = component.registry_name
    return clone


def seeded_rng(seed: int = 0) -> np.random.Generator:
    """The generator a check passes to a component (checks never share one between runs they compare)."""
    return np.random.default_rng(seed)


def defines_contract_examples(component: Component) -> bool:
    """Whether ``component``'s class supplies inputs of its own domain (a classmethod ``contract_examples``)."""
    return callable(getattr(type(component), "contract_examples", None))


def examples_for(component: Component, seed: int = 0) -> ContractExamples:
    """The inputs checks feed ``component``: its class's ``contract_examples(rng)``, else the kit's generic ones.

    The generic examples are laid out for the component's action space when it has one (a policy,
    a representation), else for a 10 x 16 grid.

    Raises:
        ContractViolationError: When ``contract_examples(rng)`` returns something else than
            :class:`~manipipe.core.testing.examples.ContractExamples`.
    """
    rng = seeded_rng(seed)
    if defines_contract_examples(component):
        examples: object = type(component).contract_examples(rng)  # type: ignore[attr-defined]
        if not isinstance(examples, ContractExamples):
            raise ContractViolationError(f"{type(component).__name__}: contract_examples(rng) must return a "
                                         f"manipipe.core.testing.ContractExamples, got {type(examples).__name__}")
        return examples
    space = getattr(component, "action_space", None)
    return default_examples(rng, action_space=space if isinstance(space, DiscreteSpace) else None)


OWN_EXAMPLES_REMEDY = "give the class a classmethod contract_examples(rng) returning ContractExamples of its domain"
"""What a skip for generic inputs tells the author of a component to do."""


@contextmanager
def skip_if_generic_inputs_rejected(component: Component, what: str, *, own_inputs: bool,
                                    remedy: str = OWN_EXAMPLES_REMEDY) -> Iterator[None]:
    """Inside the block, an :class:`InputError` on the kit's generic ``what`` becomes a :class:`SkipCheck`.

    A component that refuses the generic inputs as not its kind (a release rule that needs its own
    state type, a task whose goals need a property of its scene) cannot be checked on them; the
    skip says so and, in ``remedy``, how to give it inputs of its own. With ``own_inputs`` (the
    component supplied them) the error propagates: a component must accept its own examples.
    """
    try:
        yield
    except InputError as error:
        if own_inputs:
            raise
        raise SkipCheck(f"{type(component).__name__} refused the kit's generic {what} ({error}); {remedy}") from error


# ---------------------------------------------------------------- common checks
def check_role_base_class(component: Component) -> None:
    """The component derives from its role's base class and names a known role."""
    if component.role not in ROLES:
        _fail(component, f"role {component.role!r} is not one of {', '.join(ROLES)}; derive from a role's ABC")
    if not isinstance(component, ROLES[component.role]):
        _fail(component, f"must subclass {ROLES[component.role].__name__}")


def check_has_docstring(component: Component) -> None:
    """The class has a docstring saying what it does (shown in ``manipipe plugins`` and docs)."""
    if not (type(component).__doc__ or "").strip():
        _fail(component, "add a class docstring (Google style: one summary line, then details)")


def check_config_defaults_valid(component: Component) -> None:
    """``Config`` is a ComponentConfig whose defaults validate, and the component holds one."""
    config_class = type(component).Config
    if not (inspect.isclass(config_class) and issubclass(config_class, ComponentConfig)):
        _fail(component, "Config must subclass manipipe.core.config.ComponentConfig")
    if not isinstance(component.config, config_class):
        _fail(component, f"self.config must be a {config_class.__name__}, got {type(component.config).__name__}")
    try:
        config_class()
    except ValidationError as error:
        _fail(component, f"Config() must be valid with its defaults (give every field a default): {error}")


def check_config_rejects_unknown_keys(component: Component) -> None:
    """An unknown param is an error, not silently ignored (``extra="forbid"``)."""
    data = component.config.model_dump()
    data["__not_a_param__"] = 1
    try:
        type(component).Config.model_validate(data)
    except ValidationError:
        return
    _fail(component, "Config accepted an unknown key; inherit from ComponentConfig (extra='forbid')")


def check_config_round_trip(component: Component) -> None:
    """The config survives a JSON dump and reload (specs and run directories store it as JSON/YAML)."""
    config = component.config
    again = type(component).Config.model_validate(config.model_dump(mode="json"))
    if again != config:
        _fail(component, f"Config does not round-trip through JSON: {config!r} != {again!r}")


def check_config_immutable(component: Component) -> None:
    """A built component's config cannot be changed behind its back (a config without fields must be frozen too)."""
    config = component.config
    name = next(iter(type(config).model_fields), None)
    if name is None:
        if not type(config).model_config.get("frozen", False):
            _fail(component, "Config must be frozen (ComponentConfig sets frozen=True)")
        return
    try:
        setattr(config, name, getattr(config, name))
    except (ValidationError, TypeError, AttributeError):
        return
    _fail(component, "Config must be frozen (ComponentConfig sets frozen=True)")


def check_close_idempotent(component: Component) -> None:
    """``close()`` may be called twice; ``closed`` turns True."""
    clone = fresh(component)
    clone.close()
    clone.close()
    if not clone.closed:
        _fail(component, "after close(), .closed must be True (call super().close() or override _close only)")


COMMON_CHECKS: tuple[Check, ...] = (
    check_role_base_class,
    check_has_docstring,
    check_config_defaults_valid,
    check_config_rejects_unknown_keys,
    check_config_round_trip,
    check_config_immutable,
    check_close_idempotent,
)
"""The checks every component passes, whatever its role."""
