"""Compatibility module: the kit's shared names, from before the checks were split into one module per role.

New code imports from :mod:`manipipe.core.testing` (or :mod:`.base`, :mod:`.roles` and the role
modules ``perception_checks``, ``representation_checks``, ``policy_checks``, ``release_checks``,
``task_checks``, ``simulator_checks``, ``planner_checks``, ``primitive_checks``).
"""

from __future__ import annotations

from .base import COMMON_CHECKS, Check, ContractViolationError, SkipCheck, examples_for, fresh
from .roles import ROLE_CHECKS, checks_for

__all__ = ["COMMON_CHECKS", "ROLE_CHECKS", "Check", "ContractViolationError", "SkipCheck", "checks_for",
           "examples_for", "fresh"]
