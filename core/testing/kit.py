"""Running the contract checks: :func:`check_component` and :func:`parametrize_with_checks` for pytest."""

from __future__ import annotations

import functools
from collections.abc import Iterable
from typing import Any

from ..interfaces import Component
from .checks import Check, ContractViolationError, checks_for


class ContractError(AssertionError):
    """One or more contract checks failed; the message lists each with what to fix."""


def check_component(component: Component) -> None:
    """Run every check for ``component``'s role; raise :class:`ContractError` listing all that failed."""
    failures: list[str] = []
    for check in checks_for(component):
        try:
            check(component)
        except ContractViolationError as error:
            failures.append(f"- {check.__name__}: {error}")
        except Exception as error:
            failures.append(f"- {check.__name__}: raised {type(error).__name__}: {error}")
    if failures:
        raise ContractError(f"{type(component).__name__} fails {len(failures)} contract check(s):\n"
                            + "\n".join(failures))


def _component_id(component: Component) -> str:
    name = getattr(component, "registry_name", "") or type(component).__name__
    return f"{component.role}:{name}"


def parametrize_with_checks(components: Iterable[Component]) -> Any:
    """A ``pytest.mark.parametrize`` over ``(component, check)`` pairs with ids like ``policy:sarsa-check_x``.

    Use it as::

        @parametrize_with_checks([MyPolicy(action_space=DiscreteSpace.grid(10, 16))])
        def test_my_policy_contract(component, check):
            check(component)
    """
    import pytest

    params = []
    for component in components:
        for check in checks_for(component):
            bound: Check = functools.partial(check)
            functools.update_wrapper(bound, check)
            params.append(pytest.param(component, bound, id=f"{_component_id(component)}-{check.__name__}"))
    return pytest.mark.parametrize(("component", "check"), params)
