"""Parameters of the tabular learners ``q_learning`` and ``sarsa`` (pydantic only)."""

from __future__ import annotations

from pydantic import Field

from manipipe.core.config import ComponentConfig
from manipipe.core.schedules import EpsilonSchedule

__all__ = ["TabularConfig"]


class TabularConfig(ComponentConfig):
    """Learning rate, discount and exploration of a tabular Q-learning or SARSA policy."""

    alpha: float = Field(default=0.1, gt=0.0, le=1.0, description="TD learning rate, in (0, 1].")
    gamma: float = Field(default=0.9, ge=0.0, le=1.0, description="Discount of future rewards, in [0, 1].")
    epsilon: EpsilonSchedule = Field(
        default=EpsilonSchedule(),
        description="Exploration rate of epsilon-greedy action selection, advanced once per learn call.",
    )
    initial_q: float = Field(default=0.0, description="Q-value of every action of a state not seen yet.")
    explore_valid_only: bool = Field(
        default=False,
        description="Explore, and break greedy ties, only among the state's valid_actions when it has them.",
    )
