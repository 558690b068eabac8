"""Running the contract checks: :func:`check_component` and :func:`parametrize_with_checks` for pytest.

Three outcomes besides a pass, as in scikit-learn's ``check_estimator``:

- a check that cannot apply raises :class:`~.base.SkipCheck`: a pytest skip with its reason, or
  one :class:`~.base.ContractSkipWarning` from :func:`check_component` listing every skip;
- a check the component's class declares in ``contract_xfail`` (check name -> reason) is an
  expected failure: a strict pytest xfail, or not counted by :func:`check_component`; one that
  passes anyway is a failure, so that the declaration is removed;
- anything else a check raises is a failure naming the check.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Iterable, Mapping
from typing import Any

from ..interfaces import Component
from .base import Check, ContractSkipWarning, ContractViolationError, SkipCheck
from .roles import checks_for

__all__ = ["ContractError", "check_component", "expected_failures", "parametrize_with_checks"]


class ContractError(AssertionError):
    """One or more contract checks failed; the message lists each with what to fix."""


def expected_failures(component: Component) -> Mapping[str, str]:
    """The checks ``component``'s class declares it fails (``contract_xfail``: check name -> reason).

    Raises:
        ContractError: When ``contract_xfail`` is not a mapping of check names to non-empty reasons,
            or names a check that is not one of the component's role.
    """
    declared: object = getattr(type(component), "contract_xfail", {})
    name = type(component).__name__
    if not isinstance(declared, Mapping) or not all(
        isinstance(check, str) and isinstance(reason, str) and reason.strip() for check, reason in declared.items()
    ):
        raise ContractError(f"{name}.contract_xfail must map check names to the reason each fails, "
                            f"e.g. {{'check_policy_deterministic': 'seeds its own generator'}}")
    known = {check.__name__ for check in checks_for(component)}
    unknown = sorted(set(declared) - known)
    if unknown:
        raise ContractError(f"{name}.contract_xfail names {', '.join(unknown)}, not a check of the role "
                            f"{component.role!r}; its checks are: {', '.join(sorted(known))}")
    return dict(declared)


def _passed_although_expected_to_fail(check: Check, reason: str) -> str:
    return (f"{check.__name__} was declared an expected failure but passed; remove it from contract_xfail "
            f"(declared reason: {reason})")


def check_component(component: Component) -> None:
    """Run every check for ``component``'s role; raise :class:`ContractError` listing all that failed.

    Skipped checks are listed in one :class:`~.base.ContractSkipWarning`; checks declared in the
    class's ``contract_xfail`` are not counted when they fail, and are a failure when they pass.

    Raises:
        ContractError: When a check fails, or an expected failure passes.
    """
    expected = expected_failures(component)
    failures: list[str] = []
    skips: list[str] = []
    for check in checks_for(component):
        name = check.__name__
        try:
            check(component)
        except SkipCheck as skip:
            skips.append(f"- {name}: {skip.reason}")
            continue
        except ContractViolationError as error:
            if name not in expected:
                failures.append(f"- {name}: {error}")
            continue
        except Exception as error:
            if name not in expected:
                failures.append(f"- {name}: raised {type(error).__name__}: {error}")
            continue
        if name in expected:
            failures.append(f"- {_passed_although_expected_to_fail(check, expected[name])}")
    if skips:
        warnings.warn(f"{type(component).__name__}: {len(skips)} contract check(s) skipped:\n" + "\n".join(skips),
                      ContractSkipWarning, stacklevel=2)
    if failures:
        raise ContractError(f"{type(component).__name__} fails {len(failures)} contract check(s):\n"
                            + "\n".join(failures))


def _component_id(component: Component) -> str:
    name = getattr(component, "registry_name", "") or type(component).__name__
    return f"{component.role}:{name}"


def parametrize_with_checks(components: Iterable[Component]) -> Any:
    """A ``pytest.mark.parametrize`` over ``(component, check)`` pairs with ids like ``policy:sarsa-check_x``.

    A check that raises :class:`~.base.SkipCheck` calls ``pytest.skip(reason)``; a check named in the
    class's ``contract_xfail`` is marked ``xfail(reason=..., strict=True)``, so that it passing fails
    the test. Use it as::

        @parametrize_with_checks([MyPolicy(action_space=DiscreteSpace.grid(10, 16))])
        def test_my_policy_contract(component, check):
            check(component)

    Raises:
        ContractError: When a component's ``contract_xfail`` is malformed (see :func:`expected_failures`).
    """
    import pytest

    def skipping(check: Check) -> Check:
        @functools.wraps(check)
        def run(component: Component) -> None:
            try:
                check(component)
            except SkipCheck as skip:
                pytest.skip(skip.reason)

        return run

    params = []
    for component in components:
        expected = expected_failures(component)
        for check in checks_for(component):
            name = check.__name__
            marks = [pytest.mark.xfail(reason=expected[name], strict=True)] if name in expected else []
            params.append(pytest.param(component, skipping(check), id=f"{_component_id(component)}-{name}",
                                       marks=marks))
    return pytest.mark.parametrize(("component", "check"), params)
