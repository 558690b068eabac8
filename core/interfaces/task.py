"""Tasks: goals, reward scheme and termination."""

from __future__ import annotations

import abc
from typing import ClassVar

import numpy as np

from ..errors import InvalidInputError
from ..types import Goal, GoalContext, State
from .component import Component


class Task(Component):
    """Defines what success is: goals to sample, the reward of a step, and when an episode ends."""

    role: ClassVar[str] = "task"

    def goals(self, *, context: GoalContext, rng: np.random.Generator) -> list[Goal]:
        """The task's goal set (e.g. the 30 target shapes), made reachable for ``context``."""
        goals = self._goals(context=context, rng=rng)
        if not goals:
            raise InvalidInputError(f"{self.registry_name}: the task produced no goals")
        return goals

    def reward(self, *, state: State, action: int, next_state: State) -> float:
        """The reward for taking ``action`` in ``state`` and landing in ``next_state``."""
        value = float(self._reward(state=state, action=action, next_state=next_state))
        if not np.isfinite(value):
            raise InvalidInputError(f"{self.registry_name}: reward is not finite ({value})")
        return value

    @abc.abstractmethod
    def is_success(self, state: State) -> bool:
        """Whether ``state`` meets the goal."""

    def is_truncated(self, *, step: int) -> bool:
        """Whether the step budget is spent after ``step`` steps."""
        return False

    @abc.abstractmethod
    def _goals(self, *, context: GoalContext, rng: np.random.Generator) -> list[Goal]:
        """Build the goal set."""

    @abc.abstractmethod
    def _reward(self, *, state: State, action: int, next_state: State) -> float:
        """Compute the reward."""
