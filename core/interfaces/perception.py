"""Perception: an observation in, a percept (mask + ordered key points, or features) out."""

from __future__ import annotations

import abc
from typing import Any, ClassVar

import numpy as np

from ..errors import InvalidInputError
from ..types import ActionOutcome, Observation, Percept
from .component import Component


def check_rgb_image(rgb: object, *, owner: str) -> None:
    """Raise :class:`InvalidInputError` unless ``rgb`` is an ``(H, W, 3)`` uint8 array with H, W >= 2."""
    if not isinstance(rgb, np.ndarray):
        raise InvalidInputError(f"{owner}: image must be a numpy array, got {type(rgb).__name__}")
    if rgb.dtype != np.uint8:
        raise InvalidInputError(f"{owner}: image must be uint8 RGB, got dtype {rgb.dtype}")
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] < 2 or rgb.shape[1] < 2:
        raise InvalidInputError(f"{owner}: image must have shape (H, W, 3) with H, W >= 2, got {rgb.shape}")


class Perception(Component):
    """Turns an :class:`Observation` into a :class:`Percept`.

    ``needs_image`` says whether the component reads the camera image (validated before
    ``_perceive`` is called). ``provides`` names what its percepts carry: ``mask``, ``path``, and
    ``features:GROUP`` for a named group of features (the keys a task's representation reads); a
    task's :attr:`~manipipe.core.interfaces.task.Task.needs` must be among them. Empty: not declared
    (not checked). A scene in which nothing is found gives ``Percept(found=False,
    reason=...)``, never an exception; malformed input raises :class:`InvalidInputError`.

    A perception may also learn within an episode from what the robot's actions did (interactive
    perception): the episode loop calls :meth:`begin_episode` whenever the scene is reset and
    :meth:`observe_outcome` after every executed decision, before the next observation is perceived.
    What it keeps is its memory, read and put back by :meth:`memory_state` and
    :meth:`load_memory_state` (a simulated lookahead restores it with the scene; a checkpoint of a kept
    scene saves it). By default a perception keeps nothing: each image is perceived on its own.
    """

    role: ClassVar[str] = "perception"
    needs_image: ClassVar[bool] = True
    provides: ClassVar[frozenset[str]] = frozenset()

    def perceive(self, observation: Observation, *, rng: np.random.Generator) -> Percept:
        """Perceive ``observation``; ``rng`` seeds any randomness (e.g. random walks)."""
        if not isinstance(observation, Observation):
            raise InvalidInputError(
                f"{self.registry_name}: perceive() takes an Observation, got {type(observation).__name__}"
            )
        if self.needs_image:
            check_rgb_image(observation.image().rgb, owner=self.registry_name)
        percept = self._perceive(observation, rng=rng)
        if percept.found and percept.path is not None and (percept.path.ndim != 2 or percept.path.shape[1] != 2):
            raise InvalidInputError(f"{self.registry_name}: percept path must be (n, 2), got {percept.path.shape}")
        return percept

    def begin_episode(self) -> None:
        """Forget what earlier actions taught: the scene was reset (a new episode, or a collected target)."""

    def observe_outcome(self, outcome: ActionOutcome) -> None:
        """Hear what the last executed decision did (its grasp, release and whether the gripper caught nothing)."""
        del outcome

    def memory_state(self) -> Any:
        """What the perception has learned in this episode (plain values and arrays; None when it keeps nothing)."""
        return None

    def load_memory_state(self, state: Any) -> None:
        """Put back a memory :meth:`memory_state` returned."""
        del state

    @abc.abstractmethod
    def _perceive(self, observation: Observation, *, rng: np.random.Generator) -> Percept:
        """Do the work on an already validated observation."""
