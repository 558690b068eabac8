"""The ``stay`` release rule: let go where the gripper grasped (it carries nothing anywhere)."""

from __future__ import annotations

from typing import ClassVar

from manipipe.core.interfaces import ReleaseRule
from manipipe.core.types import GraspTarget, ReleaseTarget, State

from .config import StayReleaseConfig

__all__ = ["StayRelease"]


class StayRelease(ReleaseRule):
    """Release at the grasp target itself: its pixel, world point and angle, with no rotation.

    For tasks whose decision is a single motion (the reach-cell task moves the gripper and grasps
    nothing); the loop asks every task's release rule, so this one answers "where you are".
    """

    Config: ClassVar[type[StayReleaseConfig]] = StayReleaseConfig
    config: StayReleaseConfig

    def _release(self, *, state: State, grasp: GraspTarget) -> ReleaseTarget:
        del state
        return ReleaseTarget(pixel=None if grasp.pixel is None else grasp.pixel.copy(),
                             world=None if grasp.world is None else grasp.world.copy(),
                             angle=grasp.angle, rotation=0.0, path_index=grasp.path_index)
