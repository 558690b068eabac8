"""Settling a scene: stepping physics until its bodies are still, shared by the simulator backends.

A scene derives from :class:`SettlingScene` and supplies the hooks (its numerics ``settings``,
the stillness criterion, physics steps, the fastest vertex's speed and the current fault);
:meth:`SettlingScene.settle` is the one loop every backend runs.
"""

from __future__ import annotations

import abc
import math
from typing import Protocol

from ..errors import InvalidInputError
from ..interfaces.simulator import Scene

__all__ = ["SettlingScene", "SteppingSettings", "StillnessCriterion", "whole_timesteps"]

_ROUNDING_TOL = 1e-9
"""Slack when turning seconds into a whole number of timesteps (so 0.1 s / 2 ms is 50 steps, not 51)."""


def whole_timesteps(seconds: float, timestep: float) -> int:
    """The number of ``timestep`` s physics steps that cover ``seconds`` (rounded up, float noise ignored)."""
    return math.ceil(seconds / timestep - _ROUNDING_TOL)


class StillnessCriterion(Protocol):
    """When the bodies count as still: every vertex slower than ``velocity`` for ``hold`` seconds."""

    @property
    def velocity(self) -> float:
        """Speed threshold (m/s)."""
        ...

    @property
    def hold(self) -> float:
        """Seconds every vertex must stay below the threshold."""
        ...


class SteppingSettings(Protocol):
    """The backend numerics a settle reads: the physics timestep and how often the state is checked."""

    @property
    def timestep(self) -> float:
        """Seconds per physics step."""
        ...

    @property
    def health_interval(self) -> int:
        """Physics steps between fault checks."""
        ...


class SettlingScene(Scene):
    """A scene whose :meth:`settle` steps physics until every vertex is still, through small backend hooks."""

    settings: SteppingSettings
    """The simulator's numerics (a backend narrows it to its own config)."""

    @property
    @abc.abstractmethod
    def _stillness(self) -> StillnessCriterion:
        """The scene config's stillness criterion (its ``settle`` section)."""

    @abc.abstractmethod
    def _check_open(self) -> None:
        """Raise when the scene is closed."""

    @abc.abstractmethod
    def step(self, count: int = 1) -> None:
        """Advance physics by ``count`` timesteps."""

    @abc.abstractmethod
    def fastest_vertex(self) -> float:
        """The largest vertex speed (m/s)."""

    @abc.abstractmethod
    def fault(self) -> str | None:
        """Why the state is broken, or None when it is sound."""

    def settle(self, *, max_time: float) -> float:
        """Step until every vertex is slower than ``settle.velocity`` for ``settle.hold`` s, or ``max_time`` passes.

        Args:
            max_time: The most simulated seconds to step (a finite number >= 0).

        Returns:
            The simulated seconds stepped (none when the state is already broken; stops early when it breaks).

        Raises:
            InvalidInputError: When ``max_time`` is not a finite number >= 0.
        """
        self._check_open()
        if not (isinstance(max_time, int | float) and math.isfinite(max_time) and max_time >= 0.0):
            raise InvalidInputError(f"max_time: expected a finite number >= 0, got {max_time!r}")
        if self.fault() is not None:
            return 0.0
        stepping, stillness = self.settings, self._stillness
        dt = stepping.timestep
        limit = whole_timesteps(max_time, dt)
        hold = max(1, whole_timesteps(stillness.hold, dt))
        threshold = stillness.velocity
        interval = stepping.health_interval
        still = 0
        for k in range(1, limit + 1):
            self.step()
            fastest = self.fastest_vertex()
            if not math.isfinite(fastest):
                return k * dt
            still = still + 1 if fastest < threshold else 0
            if still >= hold:
                return k * dt
            if k % interval == 0 and self.fault() is not None:
                return k * dt
        return limit * dt

    def advance(self, seconds: float) -> float:
        """Step physics for ``seconds`` (whole timesteps, the robot held where it is); stops early on a fault.

        Raises:
            InvalidInputError: When ``seconds`` is not a finite number >= 0.
        """
        self._check_open()
        if not (isinstance(seconds, int | float) and math.isfinite(seconds) and seconds >= 0.0):
            raise InvalidInputError(f"seconds: expected a finite number >= 0, got {seconds!r}")
        dt, interval = self.settings.timestep, self.settings.health_interval
        steps = whole_timesteps(seconds, dt)
        done = 0
        while done < steps:
            chunk = min(interval, steps - done)
            self.step(chunk)
            done += chunk
            if self.fault() is not None:
                break
        return done * dt

