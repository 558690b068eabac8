"""The ``bin`` release rule: let go above the designated place position, whatever was grasped."""

from __future__ import annotations

from typing import ClassVar, cast

import numpy as np

from manipipe.core.config import ComponentConfig
from manipipe.core.interfaces.release import ReleaseRule
from manipipe.core.types import GraspTarget, ReleaseTarget, State

from .config import BinReleaseConfig
from .examples_mixin import ConveyorContractExamples

__all__ = ["BinRelease"]


class BinRelease(ConveyorContractExamples, ReleaseRule):
    """A fixed place position: the config's (the default cell's bin)."""

    Config: ClassVar[type[ComponentConfig]] = BinReleaseConfig

    def _release(self, *, state: State, grasp: GraspTarget) -> ReleaseTarget:
        del state, grasp
        position = cast(BinReleaseConfig, self.config).position
        return ReleaseTarget(world=np.asarray(position, dtype=float))
