"""Release rules: where to let go of what was grasped."""

from __future__ import annotations

import abc
from typing import ClassVar

from ..errors import InvalidInputError
from ..types import GraspTarget, ReleaseTarget, State
from .component import Component


class ReleaseRule(Component):
    """Maps a grasp in a state to a release point and angle (projection onto the target path; a fixed bin)."""

    role: ClassVar[str] = "release"

    def release(self, *, state: State, grasp: GraspTarget) -> ReleaseTarget:
        """The release target for ``grasp`` in ``state``."""
        if not isinstance(state, State):
            raise InvalidInputError(f"{self.registry_name}: state must be a State, got {type(state).__name__}")
        if not isinstance(grasp, GraspTarget):
            raise InvalidInputError(f"{self.registry_name}: grasp must be a GraspTarget, got {type(grasp).__name__}")
        return self._release(state=state, grasp=grasp)

    @abc.abstractmethod
    def _release(self, *, state: State, grasp: GraspTarget) -> ReleaseTarget:
        """Compute the release target from validated inputs."""
