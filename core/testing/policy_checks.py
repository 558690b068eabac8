"""Contract checks for grasp policies: actions in space, determinism, states untouched, learning, save/load, bad input.

A policy acts on the example states: the generic ones (small integers laid out like its action
space, :func:`~manipipe.core.testing.examples.example_states`) unless its class supplies
``contract_examples(rng)``. A policy that refuses the generic states as not its kind (an
:class:`~manipipe.core.errors.InputError`) has those checks skipped with the reason; one whose own
examples are laid out for another action space than it was built with is skipped too.
"""

from __future__ import annotations

import tempfile
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InvalidInputError
from ..interfaces import Component, GraspPolicy
from ..types import State, Transition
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
from .examples import example_transitions

__all__ = [
    "POLICY_CHECKS",
    "check_policy_actions_in_space",
    "check_policy_deterministic",
    "check_policy_does_not_mutate_state",
    "check_policy_learning",
    "check_policy_rejects_bad_input",
    "check_policy_save_load_round_trip",
]




def _fresh_policy(policy: GraspPolicy) -> GraspPolicy:
    clone = fresh(policy)
    assert isinstance(clone, GraspPolicy)
    return clone


def _states(policy: GraspPolicy) -> tuple[State, ...]:
    """The example states, or a :class:`SkipCheck` when there are none for the policy's action space."""
    examples = examples_for(policy)
    name = type(policy).__name__
    if examples.action_space is not None and examples.action_space != policy.action_space:
        raise SkipCheck(f"{name}.contract_examples(rng) gives states for the action space {examples.action_space}, "
                        f"the policy was built with {policy.action_space}; build it with that space to check it")
    if not examples.states:
        raise SkipCheck(f"{name}.contract_examples(rng) gives no states to act on")
    return examples.states


def _on_examples(policy: GraspPolicy) -> AbstractContextManager[None]:
    """A context in which the policy refusing the generic states skips the check (see base)."""
    return skip_if_generic_inputs_rejected(policy, "states", own_inputs=defines_contract_examples(policy))


def _transitions(policy: GraspPolicy, states: tuple[State, ...], seed: int) -> list[Transition]:
    return example_transitions(states, policy.action_space, seeded_rng(seed))


def _flatten(value: Any) -> Any:
    """``value`` with arrays and tuples turned into lists, so that two state dicts compare with ``==``."""
    if isinstance(value, dict):
        return {k: _flatten(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_flatten(v) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


def check_policy_actions_in_space(component: Component) -> None:
    """Actions are ints inside the action space, exploring or not."""
    policy = as_role(component, GraspPolicy)
    rng = seeded_rng(3)
    with _on_examples(policy):
        for state in _states(policy):
            for explore in (True, False):
                for _ in range(10):
                    action = policy.act(state, rng=rng, explore=explore)
                    if not policy.action_space.contains(action):
                        _fail(component, f"act() returned {action!r}, outside the action space")


def check_policy_deterministic(component: Component) -> None:
    """The same states and seed give the same actions."""
    policy = as_role(component, GraspPolicy)
    states = _states(policy)
    other = _fresh_policy(policy)
    other.load_state_dict(policy.state_dict())
    rng_a, rng_b = seeded_rng(11), seeded_rng(11)
    with _on_examples(policy):
        a = [policy.act(s, rng=rng_a) for s in states for _ in range(5)]
        b = [other.act(s, rng=rng_b) for s in states for _ in range(5)]
    if a != b:
        _fail(component, "the same seed gave different actions; use only the rng passed to act()")


def check_policy_does_not_mutate_state(component: Component) -> None:
    """Acting leaves the state unchanged."""
    policy = as_role(component, GraspPolicy)
    with _on_examples(policy):
        for state in _states(policy):
            before = state.values.copy()
            policy.act(state, rng=seeded_rng())
            if not np.array_equal(before, state.values):
                _fail(component, "act() modified state.values in place")


def check_policy_learning(component: Component) -> None:
    """A learner (``learns = True``) changes with experience and reports float metrics; others ignore it."""
    policy = as_role(component, GraspPolicy)
    clone = _fresh_policy(policy)
    transitions = _transitions(clone, _states(policy), seed=5)
    with _on_examples(policy):
        if not clone.learns:
            if any(clone.learn(t) for t in transitions):
                _fail(component, "learn() returned metrics although learns=False")
            return
        if type(clone)._learn is GraspPolicy._learn:
            _fail(component, "learns=True but _learn() is not implemented")
        before = _flatten(clone.state_dict())
        for t in transitions:
            metrics = clone.learn(t)
            if not isinstance(metrics, dict) or not all(isinstance(v, float) for v in metrics.values()):
                _fail(component, "learn() must return a dict of float metrics")
        if _flatten(clone.state_dict()) == before:
            _fail(component, f"learning from {len(transitions)} transitions left state_dict() unchanged")


def check_policy_save_load_round_trip(component: Component) -> None:
    """Saving and loading gives a policy with the same state and the same greedy actions."""
    policy = as_role(component, GraspPolicy)
    trained = _fresh_policy(policy)
    states = _states(policy)
    with _on_examples(policy):
        for t in _transitions(trained, states, seed=9):
            trained.learn(t)
    with tempfile.TemporaryDirectory() as tmp:
        path = trained.save(Path(tmp) / "policy.ckpt")
        restored = _fresh_policy(policy)
        restored.load(path)
    if _flatten(restored.state_dict()) != _flatten(trained.state_dict()):
        _fail(component, "state_dict() differs after save() + load()")
    with _on_examples(policy):
        greedy_a = [trained.act(s, rng=seeded_rng(1), explore=False) for s in states]
        greedy_b = [restored.act(s, rng=seeded_rng(1), explore=False) for s in states]
    if greedy_a != greedy_b:
        _fail(component, "greedy actions differ after save() + load()")


def check_policy_rejects_bad_input(component: Component) -> None:
    """A non-State is an InvalidInputError, and for a learner a corrupt checkpoint too."""
    policy = as_role(component, GraspPolicy)
    try:
        policy.act("not a state", rng=seeded_rng())  # type: ignore[arg-type]
    except InvalidInputError:
        pass
    else:
        _fail(component, "act() accepted a string as state")
    if not policy.learns:
        return
    with tempfile.TemporaryDirectory() as tmp:
        corrupt = Path(tmp) / "corrupt.ckpt"
        corrupt.write_bytes(b"\x00not a checkpoint\xff" * 8)
        try:
            _fresh_policy(policy).load(corrupt)
        except InvalidInputError:
            return
        except Exception as error:
            _fail(component, f"a corrupt checkpoint raised {type(error).__name__}, not InvalidInputError: {error}")
        _fail(component, "a corrupt checkpoint was loaded without error")


POLICY_CHECKS: tuple[Check, ...] = (
    check_policy_actions_in_space,
    check_policy_deterministic,
    check_policy_does_not_mutate_state,
    check_policy_learning,
    check_policy_save_load_round_trip,
    check_policy_rejects_bad_input,
)
"""Every policy check, in order."""
