"""Motion primitives: pick, drop, place, move, executed on a scene's robot through a planner."""

from __future__ import annotations

import abc
from typing import ClassVar

from ..errors import InvalidInputError
from ..types import Pose, PrimitiveResult
from .component import Component
from .planner import Planner
from .robot import Robot


class MotionPrimitive(Component):
    """One motion primitive; ``action`` names what it does (``pick``, ``drop``, ``place``, ``move``).

    Executing it never raises for a physical failure (nothing grasped, no path, a simulator fault):
    those come back as a :class:`PrimitiveResult` with ``success=False`` and a ``failure`` reason.
    """

    role: ClassVar[str] = "primitive"
    action: ClassVar[str] = "move"

    def execute(self, *, robot: Robot, target: Pose, planner: Planner | None = None) -> PrimitiveResult:
        """Execute the primitive at ``target`` on ``robot`` (through ``planner`` for an arm)."""
        if not isinstance(target, Pose):
            raise InvalidInputError(f"{self.registry_name}: target must be a Pose, got {type(target).__name__}")
        if robot.kind == "arm" and planner is None:
            raise InvalidInputError(f"{self.registry_name}: an arm needs a planner (spec section 'planner')")
        return self._execute(robot=robot, target=target, planner=planner)

    @abc.abstractmethod
    def _execute(self, *, robot: Robot, target: Pose, planner: Planner | None) -> PrimitiveResult:
        """Execute on validated inputs."""
