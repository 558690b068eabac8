"""The contract-test kit: checks every component of a role must pass, for manipipe and third parties.

Like scikit-learn's ``check_estimator`` / ``parametrize_with_checks``: each check tests one property
and fails with a message that says what to fix, or raises :class:`SkipCheck` saying why it cannot
apply; a class lists the checks it is known to fail in ``contract_xfail``. Checks feed generic,
application-free examples (:mod:`.examples`) unless the component's class supplies its own
(``contract_examples(rng)``, and for a task ``contract_goal_context()``).
"""

from .base import (
    COMMON_CHECKS,
    Check,
    ContractSkipWarning,
    ContractViolationError,
    SkipCheck,
    examples_for,
    fresh,
)
from .examples import (
    ContractExamples,
    default_examples,
    example_camera,
    example_curve_observation,
    example_goal_context,
)
from .kit import ContractError, check_component, expected_failures, parametrize_with_checks
from .roles import ROLE_CHECKS, checks_for

__all__ = [
    "COMMON_CHECKS",
    "ROLE_CHECKS",
    "Check",
    "ContractError",
    "ContractExamples",
    "ContractSkipWarning",
    "ContractViolationError",
    "SkipCheck",
    "check_component",
    "checks_for",
    "default_examples",
    "example_camera",
    "example_curve_observation",
    "example_goal_context",
    "examples_for",
    "expected_failures",
    "fresh",
    "parametrize_with_checks",
]
