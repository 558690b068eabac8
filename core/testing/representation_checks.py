"""Contract checks for shape representations: spaces, states in them, determinism, grasps, no percept, bad input.

A representation is fed the example observation, its percept and the example goal (the generic
ones: a curve on a surface and a target shape). One that refuses those as not its kind (an
:class:`~manipipe.core.errors.InputError`) has the checks that need them skipped, with the reason,
until its class supplies ``contract_examples(rng)``.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInputError
from ..interfaces import Component, ShapeRepresentation
from ..spaces import DiscreteSpace, IntegerBoxSpace
from ..types import GraspTarget, Percept, State
from .base import (
    Check,
    SkipCheck,
    _fail,
    as_role,
    defines_contract_examples,
    examples_for,
    fresh,
    skip_if_generic_inputs_rejected,
)
from .examples import ContractExamples

__all__ = [
    "REPRESENTATION_CHECKS",
    "check_representation_deterministic",
    "check_representation_grasp_targets",
    "check_representation_rejects_bad_input",
    "check_representation_spaces",
    "check_representation_state_in_space",
    "check_representation_without_percept",
]

NOTHING_PERCEIVED = Percept(found=False, reason="nothing found: contract check")
"""The percept of a perception that saw nothing."""




def _examples(component: ShapeRepresentation) -> ContractExamples:
    """The examples, or a :class:`SkipCheck` when they hold no goal or observation to represent."""
    examples = examples_for(component)
    if examples.goal is None or examples.observation is None:
        raise SkipCheck(f"{type(component).__name__}.contract_examples(rng) gives no goal and observation to "
                        "represent")
    return examples


def _represent(component: ShapeRepresentation, examples: ContractExamples, percept: Percept | None = None) -> State:
    """``represent()`` of the examples (their percept unless ``percept`` is given)."""
    assert examples.goal is not None and examples.observation is not None
    chosen = percept or examples.percept or NOTHING_PERCEIVED
    with skip_if_generic_inputs_rejected(component, "percept, goal and observation",
                                         own_inputs=defines_contract_examples(component)):
        return component.represent(chosen, goal=examples.goal, observation=examples.observation)


def check_representation_spaces(component: Component) -> None:
    """The action space is a DiscreteSpace and the state space an IntegerBoxSpace."""
    representation = as_role(component, ShapeRepresentation)
    if not isinstance(representation.action_space, DiscreteSpace):
        _fail(component, "action_space must be a manipipe.core.spaces.DiscreteSpace")
    if not isinstance(representation.state_space, IntegerBoxSpace):
        _fail(component, "state_space must be a manipipe.core.spaces.IntegerBoxSpace")


def check_representation_state_in_space(component: Component) -> None:
    """States lie in the declared state space and valid_actions matches the action space."""
    representation = as_role(component, ShapeRepresentation)
    state = _represent(representation, _examples(representation))
    if not representation.state_space.contains(state.values):
        _fail(component, "represent() returned values outside state_space")
    if state.valid_actions is not None and state.valid_actions.shape != (representation.action_space.n,):
        _fail(component, "valid_actions must be a flat bool mask over the action space")


def check_representation_deterministic(component: Component) -> None:
    """The same inputs give the same state."""
    representation = as_role(component, ShapeRepresentation)
    examples = _examples(representation)
    other = fresh(representation)
    assert isinstance(other, ShapeRepresentation)
    if not np.array_equal(_represent(representation, examples).values, _represent(other, examples).values):
        _fail(component, "the same percept and goal gave different states")


def check_representation_grasp_targets(component: Component) -> None:
    """Every action maps to a grasp target with that action and a finite world point."""
    representation = as_role(component, ShapeRepresentation)
    state = _represent(representation, _examples(representation))
    for action in range(representation.action_space.n):
        target = representation.grasp_target(state, action)
        if not isinstance(target, GraspTarget) or target.action != action:
            _fail(component, f"grasp_target(state, {action}) must return a GraspTarget for that action")
        if target.world is not None and not np.all(np.isfinite(target.world)):
            _fail(component, f"grasp_target(state, {action}) has a non-finite world point")
        if not target.void and state.valid_actions is not None and not state.valid_actions[action]:
            _fail(component, f"action {action} is marked invalid in valid_actions but its grasp is not void")


def check_representation_without_percept(component: Component) -> None:
    """A failed perception still gives a state in the space, in which no action grasps anything (all void)."""
    representation = as_role(component, ShapeRepresentation)
    examples = _examples(representation)
    try:
        state = _represent(representation, examples, NOTHING_PERCEIVED)
    except SkipCheck:
        raise
    except Exception as error:
        _fail(component, f"a not-found percept raised {type(error).__name__}: {error}")
        return
    if not representation.state_space.contains(state.values):
        _fail(component, "with nothing perceived represent() returned values outside state_space")
    if state.valid_actions is not None and np.any(state.valid_actions):
        _fail(component, "with nothing perceived no action may be marked valid in valid_actions")
    grasping = [a for a in range(representation.action_space.n) if not representation.grasp_target(state, a).void]
    if grasping:
        _fail(component, f"with nothing perceived every grasp must be void; action(s) {grasping[:5]} are not")


def check_representation_rejects_bad_input(component: Component) -> None:
    """Passing something that is not a Percept is an InvalidInputError."""
    representation = as_role(component, ShapeRepresentation)
    examples = _examples(representation)
    assert examples.goal is not None and examples.observation is not None
    try:
        representation.represent("not a percept", goal=examples.goal,  # type: ignore[arg-type]
                                 observation=examples.observation)
    except InvalidInputError:
        return
    _fail(component, "represent() accepted a string as percept")


REPRESENTATION_CHECKS: tuple[Check, ...] = (
    check_representation_spaces,
    check_representation_state_in_space,
    check_representation_deterministic,
    check_representation_grasp_targets,
    check_representation_without_percept,
    check_representation_rejects_bad_input,
)
"""Every representation check, in order."""
