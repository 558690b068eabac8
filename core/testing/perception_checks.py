"""Contract checks for perception: found, deterministic, input untouched, nothing found is a result, bad images refused.

The generic examples are camera images (a thin dark curve on a light surface, and the surface
alone); a perception that reads no image (``needs_image = False``) is checked on them only where
a check does not need the image, unless its class supplies ``contract_examples(rng)``.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from ..errors import InvalidInputError
from ..interfaces import Component, Perception
from ..types import ActionOutcome, CameraImage, GraspTarget, Observation, Percept, ReleaseTarget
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

__all__ = [
    "PERCEPTION_CHECKS",
    "check_perception_deterministic",
    "check_perception_finds_object",
    "check_perception_leaves_input_untouched",
    "check_perception_memory_round_trips",
    "check_perception_rejects_bad_image",
    "check_perception_reports_nothing_found",
]




def _observation(component: Perception, *, about_the_image: bool, blank: bool = False) -> Observation:
    """The example observation (the empty scene with ``blank``), or a :class:`SkipCheck` saying why there is none.

    A check ``about_the_image`` does not apply to a perception that reads no image; the generic
    examples (camera images) do not apply to one either unless its class brings its own.
    """
    name = type(component).__name__
    if about_the_image and not component.needs_image:
        raise SkipCheck(f"{name} reads no image (needs_image is False) and this check is about the image")
    if not component.needs_image and not defines_contract_examples(component):
        raise SkipCheck(f"{name} reads no image and the kit's generic observations are camera images; give the "
                        "class a classmethod contract_examples(rng) with observations it reads")
    examples = examples_for(component)
    observation = examples.blank_observation if blank else examples.observation
    if observation is None:
        raise SkipCheck(f"{name}.contract_examples(rng) gives no {'blank_observation' if blank else 'observation'}")
    return observation


def _perceive(component: Perception, observation: Observation, *, seed: int = 0) -> Percept:
    with skip_if_generic_inputs_rejected(component, "observation", own_inputs=defines_contract_examples(component)):
        return component.perceive(observation, rng=seeded_rng(seed))


def _same_percept(a: Percept, b: Percept) -> bool:
    def same(x: Any, y: Any) -> bool:
        if x is None or y is None:
            return x is y
        return bool(np.array_equal(x, y))

    return a.found == b.found and same(a.mask, b.mask) and same(a.path, b.path) and dict(a.features) == dict(b.features)


def check_perception_finds_object(component: Component) -> None:
    """On the example scene the percept is found; from an image, with a mask of its size and a path inside it."""
    perception = as_role(component, Perception)
    observation = _observation(perception, about_the_image=False)
    percept = _perceive(perception, observation)
    if not isinstance(percept, Percept):
        _fail(component, f"perceive() must return a Percept, got {type(percept).__name__}")
    if not percept.found:
        _fail(component, f"found nothing in the example scene ({percept.reason})")
    if not perception.needs_image:
        return
    h, w = observation.image().rgb.shape[:2]
    if percept.mask is None or percept.mask.shape != (h, w) or percept.mask.dtype != np.bool_:
        _fail(component, f"the mask must be a bool array of shape {(h, w)}")
    if percept.path is None or percept.path.ndim != 2 or len(percept.path) < 2:
        _fail(component, "the path must be an (n >= 2, 2) array of ordered key points")
    assert percept.path is not None
    if not (np.all(np.isfinite(percept.path)) and np.all(percept.path >= -0.5)
            and np.all(percept.path[:, 0] <= w + 0.5) and np.all(percept.path[:, 1] <= h + 0.5)):
        _fail(component, "path key points must be finite pixel coordinates (u, v) inside the image")


def check_perception_deterministic(component: Component) -> None:
    """The same observation and seed give the same percept."""
    perception = as_role(component, Perception)
    observation = _observation(perception, about_the_image=False)
    other = fresh(perception)
    assert isinstance(other, Perception)
    if not _same_percept(_perceive(perception, observation, seed=7), _perceive(other, observation, seed=7)):
        _fail(component, "two runs with the same seed gave different percepts; use only the rng passed in")


def check_perception_leaves_input_untouched(component: Component) -> None:
    """Perceiving does not modify the observation's image."""
    perception = as_role(component, Perception)
    observation = _observation(perception, about_the_image=True)
    before = observation.image().rgb.copy()
    _perceive(perception, observation)
    if not np.array_equal(before, observation.image().rgb):
        _fail(component, "perceive() modified the input image in place; work on a copy")


def check_perception_reports_nothing_found(component: Component) -> None:
    """An empty scene gives ``found=False`` with a reason, never an exception."""
    perception = as_role(component, Perception)
    blank = _observation(perception, about_the_image=False, blank=True)
    try:
        percept = perception.perceive(blank, rng=seeded_rng())
    except Exception as error:
        _fail(component, f"an empty scene raised {type(error).__name__}: {error}; return Percept(found=False, "
              "reason=...) instead")
        return
    if percept.found or not percept.reason:
        _fail(component, "an empty scene must give Percept(found=False) with a non-empty reason")


def check_perception_rejects_bad_image(component: Component) -> None:
    """A malformed image (float, grayscale) is an InvalidInputError with a clear message."""
    perception = as_role(component, Perception)
    frame = _observation(perception, about_the_image=True).image()
    for bad in (frame.rgb.astype(np.float32), frame.rgb[:, :, 0]):
        observation = Observation(images={"top": CameraImage(rgb=bad, camera=frame.camera)})  # type: ignore[arg-type]
        try:
            perception.perceive(observation, rng=seeded_rng())
        except InvalidInputError:
            continue
        _fail(component, f"an image of dtype {bad.dtype} and shape {bad.shape} was accepted; validate input")


def check_perception_memory_round_trips(component: Component) -> None:
    """What a perception learns from an action's outcome is its memory: put back, it perceives the same; reset, none.

    The outcome heard is a grasp on the first key point of the example's percept that caught
    nothing. Its memory (``memory_state()``) must be plain data that copies; a fresh component given
    it (``load_memory_state``) perceives as this one does, and after ``begin_episode()`` this one
    perceives as a fresh component.
    """
    perception = as_role(component, Perception)
    observation = _observation(perception, about_the_image=False)
    first = _perceive(perception, observation)
    pixel = None if first.path is None or not len(first.path) else np.array(first.path[0], dtype=np.float64)
    perception.observe_outcome(ActionOutcome(grasp=GraspTarget(action=0, cell=(0, 0), pixel=pixel),
                                             release=ReleaseTarget(), void_grasp=True))
    try:
        memory = copy.deepcopy(perception.memory_state())
    except Exception as error:
        _fail(component, f"memory_state() must be plain data that copies; copying it raised {error}")
        return
    heard = _perceive(perception, observation)
    other = fresh(perception)
    assert isinstance(other, Perception)
    other.load_memory_state(memory)
    if not _same_percept(heard, _perceive(other, observation)):
        _fail(component, "a fresh component given this one's memory_state() perceives differently; "
              "load_memory_state() must put back everything observe_outcome() changed")
    perception.begin_episode()
    again = fresh(perception)
    assert isinstance(again, Perception)
    if not _same_percept(_perceive(perception, observation), _perceive(again, observation)):
        _fail(component, "after begin_episode() the component must perceive as a fresh one (nothing remembered)")


PERCEPTION_CHECKS: tuple[Check, ...] = (
    check_perception_finds_object,
    check_perception_deterministic,
    check_perception_memory_round_trips,
    check_perception_leaves_input_untouched,
    check_perception_reports_nothing_found,
    check_perception_rejects_bad_image,
)
"""Every perception check, in order."""
