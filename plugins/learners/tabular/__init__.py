"""The ``tabular`` learner plugin: tabular Q-learning and SARSA policies.

Light registration module: it imports only the pydantic config; the policy classes are resolved
from ``"module:attribute"`` strings when built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipipe.registry.hookspecs import hookimpl

from .config import TabularConfig

if TYPE_CHECKING:
    from manipipe.registry.components import ComponentRegistry

__all__ = ["TabularConfig", "manipipe_register"]


@hookimpl
def manipipe_register(registry: ComponentRegistry) -> None:
    """Register the ``q_learning`` and ``sarsa`` policies."""
    registry.add(
        "policy",
        "q_learning",
        factory="manipipe.plugins.learners.tabular.q_learning:QLearningPolicy",
        config=TabularConfig,
        description="Tabular Q-learning (off-policy TD, epsilon-greedy) over hashed state arrays",
    )
    registry.add(
        "policy",
        "sarsa",
        factory="manipipe.plugins.learners.tabular.sarsa:SarsaPolicy",
        config=TabularConfig,
        description="Tabular SARSA (on-policy TD with the next chosen action, epsilon-greedy)",
    )
