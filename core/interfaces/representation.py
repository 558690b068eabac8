"""Shape representation: a percept and a goal in, a decision state out."""

from __future__ import annotations

import abc
from typing import ClassVar

from ..errors import InvalidInputError
from ..spaces import DiscreteSpace, IntegerBoxSpace
from ..types import Goal, GraspTarget, Observation, Percept, State
from .component import Component


class ShapeRepresentation(Component):
    """Builds the :class:`State` a policy decides on and maps a chosen action back to a grasp.

    For a deformable object seen by a camera it can be a spatial grid of the current and target
    shapes and a key-point path (action = grid cell); for objects sensed by proximity sensors, a
    discrete tuple (object speed, alignment, shape).
    """

    role: ClassVar[str] = "representation"

    @property
    @abc.abstractmethod
    def action_space(self) -> DiscreteSpace:
        """The actions a policy chooses from on states of this representation."""

    @property
    @abc.abstractmethod
    def state_space(self) -> IntegerBoxSpace:
        """Where ``State.values`` lives (checked on every :meth:`represent`)."""

    def represent(self, percept: Percept, *, goal: Goal, observation: Observation) -> State:
        """The state for ``percept`` with respect to ``goal``; ``observation`` gives camera and ground truth."""
        if not isinstance(percept, Percept):
            raise InvalidInputError(f"{self.registry_name}: represent() takes a Percept, got {type(percept).__name__}")
        if not isinstance(goal, Goal):
            raise InvalidInputError(f"{self.registry_name}: goal must be a Goal, got {type(goal).__name__}")
        state = self._represent(percept, goal=goal, observation=observation)
        self.state_space.check(state.values, owner=self.registry_name)
        if state.valid_actions is not None and state.valid_actions.shape != (self.action_space.n,):
            raise InvalidInputError(
                f"{self.registry_name}: valid_actions must have shape ({self.action_space.n},), "
                f"got {state.valid_actions.shape}"
            )
        return state

    def grasp_target(self, state: State, action: int) -> GraspTarget:
        """The grasp point (pixel and world) that ``action`` stands for in ``state``."""
        action = self.action_space.check(action, owner=f"{self.registry_name}.grasp_target")
        return self._grasp_target(state, action)

    @abc.abstractmethod
    def _represent(self, percept: Percept, *, goal: Goal, observation: Observation) -> State:
        """Build the state from validated inputs."""

    @abc.abstractmethod
    def _grasp_target(self, state: State, action: int) -> GraspTarget:
        """Map a valid action to its grasp target."""
