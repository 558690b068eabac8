"""The simulator base both rope backends share: scene-config checks and closing the scenes it built."""

from __future__ import annotations

import abc
import weakref
from collections.abc import Mapping
from typing import Any, ClassVar

from ..config import ComponentConfig
from ..errors import InputError, ManipipeError
from ..interfaces.simulator import Scene, SceneConfig, Simulator
from .rope_on_table import RopeOnTableConfig

__all__ = ["RopeSimulator"]


class RopeSimulator(Simulator):
    """A backend that builds ``rope_on_table`` scenes; closing it closes every scene it built.

    Subclasses set ``engine`` (for messages), a ``Config`` with a ``scene`` field, and implement
    :meth:`_build_scene`.
    """

    engine: ClassVar[str] = "rope"

    def __init__(self, config: ComponentConfig | Mapping[str, Any] | None = None) -> None:
        super().__init__(config)
        self._scenes: weakref.WeakSet[Scene] = weakref.WeakSet()

    def _create_scene(self, config: SceneConfig | None, *, seed: int) -> Scene:
        if self.closed:
            raise ManipipeError(f"the {self.engine} simulator is closed")
        scene_config = getattr(self.config, "scene", None) if config is None else config
        if not isinstance(scene_config, RopeOnTableConfig):
            raise InputError(f"the {self.engine.lower()} simulator builds 'rope_on_table' scenes, got "
                             f"{getattr(scene_config, 'kind', type(scene_config).__name__)!r}")
        scene = self._build_scene(scene_config, seed=seed)
        self._scenes.add(scene)
        return scene

    @abc.abstractmethod
    def _build_scene(self, config: RopeOnTableConfig, *, seed: int) -> Scene:
        """Build the live scene for a validated config."""

    def _close(self) -> None:
        for scene in list(self._scenes):
            scene.close()
