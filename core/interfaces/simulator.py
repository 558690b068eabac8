"""Simulators and the live scenes they build from backend-neutral scene configs."""

from __future__ import annotations

import abc
from typing import Any, ClassVar

from ..config import ComponentConfig
from ..errors import ManipipeError
from ..types import GoalContext, Observation, Scenario, SceneHealth
from .component import Component
from .robot import Robot


class SceneConfig(ComponentConfig):
    """A backend-neutral scene description (``rope_on_table``, ``conveyor``); every backend reads the same one."""

    kind: str


class Scene(abc.ABC):
    """A live simulated world: reset it to a scenario, look at it, move its robot, check its health."""

    config: SceneConfig

    @abc.abstractmethod
    def reset(self, *, seed: int, scenario: Scenario | None = None) -> Observation:
        """Put the world into the scenario's initial configuration (a seeded random one when None)."""

    @abc.abstractmethod
    def observe(self) -> Observation:
        """Render the cameras and read the sensors (with the robot out of view)."""

    @property
    @abc.abstractmethod
    def robot(self) -> Robot:
        """The robot primitives drive."""

    @abc.abstractmethod
    def settle(self, *, max_time: float) -> float:
        """Step physics until the scene is still or ``max_time`` simulated seconds pass; return the time taken."""

    @abc.abstractmethod
    def goal_context(self) -> GoalContext:
        """What tasks need to make goals reachable here (rope length, workspace, camera, table height)."""

    @abc.abstractmethod
    def health(self) -> SceneHealth:
        """Whether the state is finite and not exploding."""

    @abc.abstractmethod
    def close(self) -> None:
        """Free the engine; calling it again does nothing."""

    @property
    def supports_snapshots(self) -> bool:
        """Whether :meth:`save_state` / :meth:`restore_state` are implemented (planning needs them)."""
        return type(self).save_state is not Scene.save_state

    def save_state(self) -> Any:
        """A snapshot of the world (the gripper open) that :meth:`restore_state` returns to bit for bit.

        Raises:
            ManipipeError: When the backend cannot save its state, or the gripper holds something.
        """
        raise ManipipeError(f"{type(self).__name__} cannot save its state")

    def restore_state(self, snapshot: Any) -> None:
        """Return to a snapshot taken by :meth:`save_state` of this scene."""
        raise ManipipeError(f"{type(self).__name__} cannot restore a state")

    def discard_state(self, snapshot: Any) -> None:
        """Free a snapshot that will not be restored again (a no-op where snapshots hold no engine memory)."""
        del snapshot


class Simulator(Component):
    """A physics backend (MuJoCo, PyBullet) that builds :class:`Scene` s from backend-neutral configs."""

    role: ClassVar[str] = "simulator"

    def create_scene(self, config: SceneConfig | None = None, *, seed: int) -> Scene:
        """Build a scene from ``config`` (the simulator's configured scene when None)."""
        return self._create_scene(config, seed=seed)

    @abc.abstractmethod
    def _create_scene(self, config: SceneConfig | None, *, seed: int) -> Scene:
        """Build the scene."""
