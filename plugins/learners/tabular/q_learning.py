"""Tabular Q-learning (off-policy TD control)."""

from __future__ import annotations

from typing import ClassVar

from manipipe.core.types import Transition

from .base import TabularPolicy

__all__ = ["QLearningPolicy"]


class QLearningPolicy(TabularPolicy):
    """``Q(s,a) += alpha * (r + gamma * max_a' Q(s',a') * (1 - terminated) - Q(s,a))``.

    A truncated transition (time limit) is not terminal: it still bootstraps from ``s'``.
    """

    algorithm: ClassVar[str] = "q_learning"

    def _td_target(self, transition: Transition, reward: float) -> float:
        if not self._bootstrap(transition):
            return reward
        return reward + self.settings.gamma * self.table.max_value(self.key(transition.next_state))
