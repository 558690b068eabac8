"""Gymnasium environment ``manipipe/RopeReshape-v0``: the rope pipeline with the grasp cell as the action.

Observation: the state grid ``s = 2 M_t + M*`` (``uint8``, values 0..3, shape ``(rows, cols)``).
Action: the grasp cell, ``Discrete(rows * cols)`` (row-major). Everything else in a decision
step (perception, grasp point, projection release, pick and drop, settle, Eq. 3 reward) is the
spec's pipeline. ``info`` reports rho, void grasps, perception failures and simulator faults.
"""

from __future__ import annotations

import os
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .errors import InputError
from .pipeline import Pipeline
from .spec import ResolvedSpec, load_spec, load_spec_text
from .types import Goal, Observation, Scenario, State

ENV_ID = "manipipe/RopeReshape-v0"


def _resolve(spec: str | os.PathLike[str] | ResolvedSpec | dict[str, Any], overrides: tuple[str, ...]) -> ResolvedSpec:
    if isinstance(spec, ResolvedSpec):
        return spec
    if isinstance(spec, dict):
        import yaml

        return load_spec_text(yaml.safe_dump(spec), file="<spec dict>", overrides=overrides)
    return load_spec(spec, overrides=overrides)


class RopeReshapeEnv(gym.Env[np.ndarray, np.int64]):
    """The rope-reshaping pipeline of a spec as a Gymnasium environment.

    Args:
        spec: a spec file, a :class:`ResolvedSpec`, or a spec as a dict.
        overrides: ``dotted.key=value`` overrides applied to the spec.
        render_mode: ``"rgb_array"`` returns the last camera image from :meth:`render`.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(self, spec: str | os.PathLike[str] | ResolvedSpec | dict[str, Any], *,
                 overrides: tuple[str, ...] = (), render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.pipeline = Pipeline(_resolve(spec, tuple(overrides)))
        space = self.pipeline.representation.state_space
        self.observation_space = spaces.Box(low=space.low, high=space.high, shape=space.shape, dtype=np.uint8)
        self.action_space = spaces.Discrete(self.pipeline.action_space.n)
        self.render_mode = render_mode
        self._goals: list[Goal] | None = None
        self._state: State | None = None
        self._goal: Goal | None = None
        self._observation: Observation | None = None
        self._steps = 0

    def _info(self, state: State, **extra: Any) -> dict[str, Any]:
        from .dlo.state import overlap_score

        return {"rho": float(overlap_score(state.values)), "step": self._steps, **extra}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None,
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: a seeded random initial rope and a goal (``options={"goal": index}`` to choose)."""
        super().reset(seed=seed)
        if self._goals is None:
            self._goals = self.pipeline.goals("train")
        if options and "goal" in options:
            index = int(options["goal"])
        else:
            index = int(self.np_random.integers(len(self._goals)))
        self._goal = self._goals[index % len(self._goals)]
        scenario = Scenario(name=f"gym-{index}", goal=self._goal, seed=int(self.np_random.integers(2**31 - 1)))
        self._observation, _, self._state = self.pipeline.reset(scenario)
        self._steps = 0
        return self._state.values.astype(np.uint8), self._info(self._state, goal=self._goal.name)

    def step(self, action: np.int64) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Grasp cell ``action``, release by the spec's rule, and return the new grid and Eq. 3 reward."""
        if self._state is None or self._goal is None:
            raise InputError("call reset() before step()")
        if not self.action_space.contains(action):
            raise InputError(f"action {action!r} is outside Discrete({self.pipeline.action_space.n})")
        observation, _, next_state, record = self.pipeline.act(self._state, int(action), self._goal, step=self._steps)
        self._steps += 1
        if observation.images:
            self._observation = observation
        self._state = next_state
        info = self._info(next_state, void_grasp=record.void_grasp, perception_failed=record.perception_failed,
                          fault=record.fault, reward_rho_before=record.rho_before)
        return next_state.values.astype(np.uint8), record.reward, record.terminated, record.truncated, info

    def render(self) -> np.ndarray | None:
        """The last camera image (``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array" or self._observation is None or not self._observation.images:
            return None
        return self._observation.image().rgb

    def close(self) -> None:
        """Close the pipeline (scene, renderer, components)."""
        self.pipeline.close()
