"""Transition models: what a grasp would do from the current state, for planning policies."""

from __future__ import annotations

import abc
from collections.abc import Mapping
from contextlib import AbstractContextManager
from dataclasses import dataclass, field

from ..types import State


@dataclass(frozen=True)
class Prediction:
    """The outcome of one action predicted by a :class:`TransitionModel`.

    Attributes:
        next_state: the state after the action (the input state when the step failed).
        reward: the task's reward for the step.
        metrics: the task's metrics of the step (:meth:`~manipipe.core.interfaces.task.Task.metrics`).
        terminated: whether the task would count the step as a success.
        failed: whether the step failed (a simulator fault, or perception lost the object); ``message`` says why.
        message: the failure's reason ("" when none).
    """

    next_state: State
    reward: float
    terminated: bool
    metrics: Mapping[str, float] = field(default_factory=dict)
    failed: bool = False
    message: str = ""


class TransitionModel(abc.ABC):
    """Predicts the outcome of an action from the live scene's current state, leaving the scene as it was.

    A planning policy (``GraspPolicy.uses_model``) is lent one by the pipeline
    (:meth:`GraspPolicy.bind_model`); ``state`` must be the state the scene is in now.
    """

    @property
    def available(self) -> bool:
        """Whether :meth:`predict` can run now (e.g. the scene can save and restore its state)."""
        return True

    @abc.abstractmethod
    def predict(self, state: State, action: int) -> Prediction:
        """What ``action`` in ``state`` would lead to; the scene (and every RNG) is unchanged afterwards."""

    @abc.abstractmethod
    def branch(self, state: State, action: int) -> AbstractContextManager[Prediction]:
        """Take ``action`` for the length of a ``with`` block, then undo it.

        Inside the block the scene is in the predicted state (so :meth:`predict` looks a second step
        ahead); leaving the block restores the scene and every RNG.
        """


__all__ = ["Prediction", "TransitionModel"]
