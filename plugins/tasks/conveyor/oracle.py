"""The ``conveyor_oracle`` policy: the hand-marked best coordinates of the episode's true condition.

It reads the privileged goal (:attr:`~.state.ConveyorState.goal`: the object's true class, speed and
lane, with the task's hand-marked best actions) instead of the perceived classes: over the object's
lane, the lowest pre-pick, fingers closing across the belt; the controller then intercepts the
object at the pick row at the time its motion predicts. It is the upper bound of the learners
and the source of the ``negative_bonus`` reward's best coordinates.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from manipipe.core.config import ComponentConfig
from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces.policy import GraspPolicy
from manipipe.core.types import State

from .config import ConveyorOracleConfig
from .examples_mixin import ConveyorContractExamples
from .state import ConveyorState

__all__ = ["ConveyorOraclePolicy"]


class ConveyorOraclePolicy(ConveyorContractExamples, GraspPolicy):
    """Takes the goal's hand-marked best action of the phase (see the module docstring)."""

    Config: ClassVar[type[ComponentConfig]] = ConveyorOracleConfig
    learns: ClassVar[bool] = False

    def _act(self, state: State, *, rng: np.random.Generator, explore: bool) -> int:
        del rng, explore
        if not isinstance(state, ConveyorState):
            raise InvalidInputError(f"{self.registry_name}: needs a ConveyorState (task conveyor_pick_place, "
                                    f"representation phase_tuple), got {type(state).__name__}")
        goal = state.goal
        if goal is None or goal.best_pre_pick < 0 or goal.best_pick < 0:
            raise InvalidInputError(f"{self.registry_name}: the state's goal has no hand-marked best actions "
                                    "(goals of the conveyor_pick_place task have them)")
        if state.phase == "pre_pick":
            return goal.best_pre_pick
        if state.phase == "pick":
            return goal.best_pick
        return 0
