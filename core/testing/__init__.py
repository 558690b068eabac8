"""The contract-test kit: checks every component of a role must pass, for manipipe and third parties.

Like scikit-learn's ``check_estimator`` / ``parametrize_with_checks``: each check tests one property
and fails with a message that says what to fix.
"""

from .checks import COMMON_CHECKS, ROLE_CHECKS, Check, ContractViolationError, checks_for, examples_for, fresh
from .examples import ContractExamples, default_examples, example_camera, example_rope_observation
from .kit import ContractError, check_component, parametrize_with_checks

__all__ = [
    "COMMON_CHECKS",
    "ROLE_CHECKS",
    "Check",
    "ContractError",
    "ContractExamples",
    "ContractViolationError",
    "check_component",
    "checks_for",
    "default_examples",
    "example_camera",
    "example_rope_observation",
    "examples_for",
    "fresh",
    "parametrize_with_checks",
]
