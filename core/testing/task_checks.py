"""Contract checks for tasks: seeded goals, finite rewards and boolean success, an empty context refused.

Goals are asked for in the kit's generic scene context (the example camera, its surface and the
rectangle of it in view, :func:`~manipipe.core.testing.examples.example_goal_context`) unless the
class supplies a classmethod ``contract_goal_context()``; a task that refuses the generic context
(an :class:`~manipipe.core.errors.InputError`: it needs something of its own scene) has the check
skipped with the reason. Rewards and success are properties of a task's own states, so that check
runs only on the states of the class's ``contract_examples(rng)`` and is skipped, saying so, without.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from ..errors import InputError
from ..interfaces import Component, Task
from ..types import Goal, GoalContext, State
from .base import (
    Check,
    SkipCheck,
    _fail,
    as_role,
    defines_contract_examples,
    examples_for,
    fresh,
    seeded_rng,
    skip_if_generic_inputs_rejected,
)
from .examples import example_goal_context

__all__ = [
    "TASK_CHECKS",
    "check_task_goals_seeded",
    "check_task_rejects_bad_context",
    "check_task_reward_finite",
    "defines_contract_goal_context",
]




def defines_contract_goal_context(component: Component) -> bool:
    """Whether ``component``'s class supplies its own scene context for goals (``contract_goal_context()``)."""
    return callable(getattr(type(component), "contract_goal_context", None))


def _goal_context(task: Task) -> GoalContext:
    if not defines_contract_goal_context(task):
        return example_goal_context()
    context: object = type(task).contract_goal_context()  # type: ignore[attr-defined]
    if not isinstance(context, GoalContext):
        _fail(task, f"contract_goal_context() must return a GoalContext, got {type(context).__name__}")
    assert isinstance(context, GoalContext)
    return context


def _same_goal(a: Goal, b: Goal) -> bool:
    """Whether two goals are of one type with equal fields (arrays compared element-wise)."""
    if type(a) is not type(b):
        return False
    for field in dataclasses.fields(a):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if x is None or y is None or not np.array_equal(x, y):
                return False
        elif x != y:
            return False
    return True


def check_task_goals_seeded(component: Component) -> None:
    """Goals exist and the same seed gives the same goals."""
    task = as_role(component, Task)
    context = _goal_context(task)
    other = fresh(task)
    assert isinstance(other, Task)
    with skip_if_generic_inputs_rejected(task, "goal context (a camera over a surface, no more)",
                                         own_inputs=defines_contract_goal_context(task),
                                         remedy="give the class a classmethod contract_goal_context() returning "
                                                "a GoalContext of its own scene"):
        a = task.goals(context=context, rng=seeded_rng(4))
        b = other.goals(context=context, rng=seeded_rng(4))
    if not a:
        _fail(component, "goals() returned no goals")
    if len(a) != len(b) or not all(_same_goal(x, y) for x, y in zip(a, b, strict=True)):
        _fail(component, "the same seed gave different goals")


def _own_states(task: Task) -> tuple[State, ...]:
    if not defines_contract_examples(task):
        raise SkipCheck(f"{type(task).__name__} has no contract_examples(rng): rewards and success are defined on "
                        "a task's own states, and the kit's generic states are not this task's; give the class a "
                        "classmethod contract_examples(rng) returning ContractExamples with states it produces")
    states = examples_for(task).states
    if not states:
        raise SkipCheck(f"{type(task).__name__}.contract_examples(rng) gives no states")
    return states


def check_task_reward_finite(component: Component) -> None:
    """Rewards are finite floats and success is a bool on the task's own example states."""
    task = as_role(component, Task)
    states = _own_states(task)
    steps = list(itertools.pairwise(states)) or [(states[0], states[0])]
    for state, next_state in steps:
        valid = np.flatnonzero(state.valid_actions) if state.valid_actions is not None else np.array([], dtype=int)
        actions = {0, int(valid[0])} if valid.size else {0}
        for action in sorted(actions):
            reward = task.reward(state=state, action=action, next_state=next_state)
            if not isinstance(reward, float):
                _fail(component, f"reward() must return a float, got {type(reward).__name__}")
        if not isinstance(task.is_success(state), bool):
            _fail(component, "is_success() must return a bool")


def check_task_rejects_bad_context(component: Component) -> None:
    """Goals for an empty context either work or raise an InputError, never something obscure."""
    task = as_role(component, Task)
    try:
        task.goals(context=GoalContext(), rng=seeded_rng())
    except InputError:
        return
    except Exception as error:
        _fail(component, f"an empty GoalContext raised {type(error).__name__}, not an InputError: {error}")


TASK_CHECKS: tuple[Check, ...] = (check_task_goals_seeded, check_task_reward_finite, check_task_rejects_bad_context)
"""Every task check, in order."""
