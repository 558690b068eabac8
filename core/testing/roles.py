"""The registry of contract checks by role: which checks :func:`checks_for` gives a component.

Each role's checks live in a module of their own (``perception_checks``, ``representation_checks``,
``policy_checks``, ``release_checks``, ``task_checks``, ``simulator_checks``, ``planner_checks``,
``primitive_checks``), each importing only :mod:`.base`; this module is the one place that
imports them all.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from ..interfaces import Component
from .base import COMMON_CHECKS, Check
from .perception_checks import PERCEPTION_CHECKS
from .planner_checks import PLANNER_CHECKS
from .policy_checks import POLICY_CHECKS
from .primitive_checks import PRIMITIVE_CHECKS
from .release_checks import RELEASE_CHECKS
from .representation_checks import REPRESENTATION_CHECKS
from .simulator_checks import SIMULATOR_CHECKS
from .task_checks import TASK_CHECKS

__all__ = ["ROLE_CHECKS", "checks_for"]

ROLE_CHECKS: Mapping[str, tuple[Check, ...]] = MappingProxyType({
    "perception": PERCEPTION_CHECKS,
    "representation": REPRESENTATION_CHECKS,
    "policy": POLICY_CHECKS,
    "release": RELEASE_CHECKS,
    "task": TASK_CHECKS,
    "simulator": SIMULATOR_CHECKS,
    "planner": PLANNER_CHECKS,
    "primitive": PRIMITIVE_CHECKS,
})
"""The role-specific checks of each role (the common checks come first for every role)."""


def checks_for(component: Component) -> tuple[Check, ...]:
    """Every check that applies to ``component``: the common ones, then its role's."""
    return COMMON_CHECKS + ROLE_CHECKS.get(component.role, ())
