"""Contract checks for release rules: a valid release for each example grasp, determinism, bad input refused.

A release rule is given the example states with the example grasp in each (the generic ones: grid
states and a grasp at a valid cell's centre on the example surface). One that refuses those as not
its kind (an :class:`~manipipe.core.errors.InputError`, e.g. it needs its own state type) has the
checks skipped with the reason until its class supplies ``contract_examples(rng)``.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInputError
from ..interfaces import Component, ReleaseRule
from ..types import GraspTarget, ReleaseTarget, State
from .base import (
    Check,
    SkipCheck,
    _fail,
    as_role,
    defines_contract_examples,
    examples_for,
    skip_if_generic_inputs_rejected,
)

__all__ = [
    "RELEASE_CHECKS",
    "check_release_deterministic",
    "check_release_rejects_bad_input",
    "check_release_target_valid",
]




def _grasped_states(rule: ReleaseRule) -> list[tuple[State, GraspTarget]]:
    """The example states paired with their grasps, or a :class:`SkipCheck` when there are none."""
    examples = examples_for(rule)
    name = type(rule).__name__
    if not examples.states or not examples.grasps:
        raise SkipCheck(f"{name}.contract_examples(rng) gives {len(examples.states)} state(s) and "
                        f"{len(examples.grasps)} grasp(s); a release check needs states with one grasp each")
    if len(examples.grasps) != len(examples.states):
        _fail(rule, f"contract_examples(rng) gives {len(examples.states)} states but {len(examples.grasps)} grasps; "
                    "give one grasp per state, in the same order")
    return list(zip(examples.states, examples.grasps, strict=True))


def _release(rule: ReleaseRule, state: State, grasp: GraspTarget) -> ReleaseTarget:
    with skip_if_generic_inputs_rejected(rule, "states and grasps", own_inputs=defines_contract_examples(rule)):
        return rule.release(state=state, grasp=grasp)


def _same(a: object, b: object) -> bool:
    """Whether two release fields are equal (None only to None; NaN equal to NaN: determinism, not validity)."""
    if a is None or b is None:
        return a is b
    return bool(np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float), equal_nan=True))


def check_release_target_valid(component: Component) -> None:
    """Each example grasp releases at a finite world point (inside the image, if a pixel), with finite angles."""
    rule = as_role(component, ReleaseRule)
    observation = examples_for(rule).observation
    image_size = observation.image().rgb.shape[:2] if observation is not None and observation.images else None
    for state, grasp in _grasped_states(rule):
        target = _release(rule, state, grasp)
        if not isinstance(target, ReleaseTarget):
            _fail(component, f"release() must return a ReleaseTarget, got {type(target).__name__}")
        if target.world is None or not np.all(np.isfinite(target.world)):
            _fail(component, "the release world point must be given and finite")
        if not (np.isfinite(target.angle) and np.isfinite(target.rotation)):
            _fail(component, "release angle and rotation must be finite")
        if target.pixel is not None and image_size is not None:
            height, width = image_size
            u, v = target.pixel
            if not (-0.5 <= u <= width + 0.5 and -0.5 <= v <= height + 0.5):
                _fail(component, f"release pixel {target.pixel} is outside the {width}x{height} image")


def check_release_deterministic(component: Component) -> None:
    """The same state and grasp give the same release."""
    rule = as_role(component, ReleaseRule)
    for state, grasp in _grasped_states(rule):
        a, b = _release(rule, state, grasp), _release(rule, state, grasp)
        if not all(_same(x, y) for x, y in ((a.world, b.world), (a.pixel, b.pixel), (a.angle, b.angle),
                                           (a.rotation, b.rotation), (a.path_index, b.path_index))):
            _fail(component, "the same grasp gave different releases")


def check_release_rejects_bad_input(component: Component) -> None:
    """A non-State is an InvalidInputError."""
    rule = as_role(component, ReleaseRule)
    grasp = GraspTarget(action=0, cell=(0, 0))
    try:
        rule.release(state="not a state", grasp=grasp)  # type: ignore[arg-type]
    except InvalidInputError:
        return
    _fail(component, "release() accepted a string as state")


RELEASE_CHECKS: tuple[Check, ...] = (check_release_target_valid, check_release_deterministic,
                                     check_release_rejects_bad_input)
"""Every release check, in order."""
