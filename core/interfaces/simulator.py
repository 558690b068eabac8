"""Simulators and the live scenes they compile from a task's backend-neutral scene description."""

from __future__ import annotations

import abc
import weakref
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar

from pydantic import Field, field_validator

from ..config import ComponentConfig
from ..errors import InputError, ManipipeError
from ..types import GoalContext, Observation, Scenario, SceneHealth
from .component import Component
from .robot import Robot

if TYPE_CHECKING:
    from ..scenes.description import SceneDescription


class SceneConfig(ComponentConfig):
    """A task's scene params (``kind`` names the scene); the task turns them into a scene description."""

    kind: str


class SimulatorConfig(ComponentConfig):
    """Params every simulator shares: its engine's numerics. The scene is the task's (``task.params.scene``)."""

    scene: Any = Field(default=None, description="Not a simulator param: the scene is described by the task, "
                       "under task.params.scene (an error when given here).")

    @field_validator("scene")
    @classmethod
    def _scene_is_the_tasks(cls, value: Any) -> Any:
        if value is not None:
            raise ValueError("the scene moved to the task: put this block under task.params.scene")
        return value


class Scene(abc.ABC):
    """A live simulated world: reset it to a scenario, look at it, move its robot, check its health."""

    config: SceneDescription

    @abc.abstractmethod
    def reset(self, *, seed: int, scenario: Scenario | None = None) -> Observation:
        """Put the world into the scenario's initial configuration (a seeded random one when None)."""

    @abc.abstractmethod
    def observe(self) -> Observation:
        """Render the cameras and read the sensors (with the robot out of view)."""

    def read_sensors(self) -> Observation:
        """Read the sensors only (their readings, time series and the time; no camera frame, no ground truth).

        What a controller polls while it waits for a signal; :meth:`observe` by default.
        """
        return self.observe()

    @property
    @abc.abstractmethod
    def robot(self) -> Robot:
        """The robot primitives drive."""

    @abc.abstractmethod
    def settle(self, *, max_time: float) -> float:
        """Step physics until the scene is still or ``max_time`` simulated seconds pass; return the time taken."""

    def advance(self, seconds: float) -> float:
        """Step physics for ``seconds`` simulated seconds, the robot holding still; returns the seconds stepped.

        Raises:
            ManipipeError: When the backend cannot step its physics on demand.
        """
        raise ManipipeError(f"{type(self).__name__} cannot advance its physics")

    @abc.abstractmethod
    def goal_context(self) -> GoalContext:
        """What tasks need to make goals reachable here (cable length, workspace, camera, surface height)."""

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

    @property
    def supports_state_export(self) -> bool:
        """Whether :meth:`export_state` / :meth:`import_state` are implemented (kept scenes' checkpoints need them)."""
        return type(self).export_state is not Scene.export_state

    def export_state(self) -> dict[str, Any]:
        """The world as plain data (numpy arrays and numbers) that :meth:`import_state` puts back in another process.

        What :meth:`save_state` keeps, made to outlive the engine: a training checkpoint carries it when
        the scene goes on across episodes (``train.keep_scene``), so a resumed run continues on the same
        world bit for bit. The gripper must be open.

        Raises:
            ManipipeError: When the backend cannot export its state, or the gripper holds something.
        """
        raise ManipipeError(f"{type(self).__name__} cannot export its state")

    def import_state(self, state: Mapping[str, Any]) -> None:
        """Return to a state :meth:`export_state` exported from a scene built from the same description.

        Raises:
            InputError: The state is of another engine or of a scene with other bodies.
        """
        raise ManipipeError(f"{type(self).__name__} cannot import a state")


class Simulator(Component):
    """A physics backend (MuJoCo, PyBullet) that compiles a task's scene description into live :class:`Scene` s.

    Closing the simulator closes every scene it built. A backend implements :meth:`_build_scene`
    and sets ``engine`` (for messages).
    """

    role: ClassVar[str] = "simulator"
    engine: ClassVar[str] = "simulator"

    def __init__(self, config: ComponentConfig | Mapping[str, Any] | None = None) -> None:
        super().__init__(config)
        self._scenes: weakref.WeakSet[Scene] = weakref.WeakSet()

    def create_scene(self, description: SceneDescription, *, seed: int) -> Scene:
        """Compile ``description`` (a task's :meth:`~manipipe.core.interfaces.task.Task.scene_description`)."""
        from ..scenes.description import SceneDescription

        if self.closed:
            raise ManipipeError(f"the {self.engine} simulator is closed")
        if not isinstance(description, SceneDescription):
            raise InputError(f"the {self.engine} simulator compiles a SceneDescription (a task's scene), got "
                             f"{type(description).__name__}")
        scene = self._build_scene(description, seed=seed)
        self._scenes.add(scene)
        return scene

    @abc.abstractmethod
    def _build_scene(self, description: SceneDescription, *, seed: int) -> Scene:
        """Compile the scene."""

    def _close(self) -> None:
        for scene in list(self._scenes):
            scene.close()
