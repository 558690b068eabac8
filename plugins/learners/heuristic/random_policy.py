"""The ``random`` baseline: a uniformly random grasp cell."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from manipipe.core.config import ComponentConfig
from manipipe.core.interfaces.policy import GraspPolicy
from manipipe.core.types import State

from .config import RandomConfig

__all__ = ["RandomPolicy"]


class RandomPolicy(GraspPolicy):
    """Uniform over all actions of the space, whatever the state (void grasps included)."""

    Config: ClassVar[type[ComponentConfig]] = RandomConfig
    learns: ClassVar[bool] = False

    def _act(self, state: State, *, rng: np.random.Generator, explore: bool) -> int:
        return int(rng.integers(self.action_space.n))
