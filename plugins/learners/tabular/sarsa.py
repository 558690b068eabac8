"""Tabular SARSA (on-policy TD control)."""

from __future__ import annotations

from typing import ClassVar

from manipipe.core.errors import InvalidInputError
from manipipe.core.types import Transition

from .base import TabularPolicy

__all__ = ["SarsaPolicy"]


class SarsaPolicy(TabularPolicy):
    """``Q(s,a) += alpha * (r + gamma * Q(s',a') - Q(s,a))`` with ``a' = transition.next_action``.

    A terminal transition's target is ``r``. Every other one, truncated included, needs the action
    actually chosen in ``s'`` (``next_action``); SARSA never uses ``max_a' Q(s',a')``.
    """

    algorithm: ClassVar[str] = "sarsa"
    needs_next_action: ClassVar[bool] = True

    def _td_target(self, transition: Transition, reward: float) -> float:
        if not self._bootstrap(transition):
            return reward
        if transition.next_action is None:
            raise InvalidInputError(
                f"{self.registry_name}: SARSA needs the next action: a transition that is not terminated "
                "(truncated ones included) must carry next_action, the action chosen in next_state"
            )
        next_action = self.action_space.check(
            transition.next_action, owner=f"{self.registry_name}.learn (transition.next_action)"
        )
        q_next = self.table.values(self.key(transition.next_state))[next_action]
        return reward + self.settings.gamma * float(q_next)
