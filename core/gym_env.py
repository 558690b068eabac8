"""A spec's pipeline as a Gymnasium environment, for any task: spaces come from the representation.

Observation: the decision state's ``values`` (the representation's ``state_space``, as the
smallest unsigned integer type that holds it). Action: ``Discrete(n)`` over the representation's
action space. Everything else in a decision step (perception, grasp and release targets, the
task's primitives, reward) is the spec's pipeline. ``terminated`` is the task's own end (success);
``truncated`` its step budget (the task's ``is_truncated``: :func:`make` wraps the environment in
Gymnasium's ``TimeLimit`` at that budget) or a simulator fault. Every ``reset`` and ``step`` gives
``info`` the same keys: the task's progress metric, ``step``, ``goal``, ``is_success``,
``action_mask`` (``int8``, 1 where the state says the action is valid: Gymnasium's masking
convention), ``void_grasp``, ``perception_failed``, ``fault`` and the task's ``metrics``. A step
after the episode ended raises :class:`InputError` until ``reset``. Tasks register their own ids
with :func:`make` (or a subclass of :class:`PipelineEnv`) as the entry point.
"""

from __future__ import annotations

import os
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .episode import StepRecord
from .errors import InputError
from .pipeline import Pipeline
from .spec import ResolvedSpec, load_spec, load_spec_text
from .types import Goal, Observation, Scenario, State

__all__ = ["PipelineEnv", "make", "step_budget"]


def step_budget(task: Any, *, most: int = 100_000) -> int | None:
    """The first step count after which ``task.is_truncated`` ends an episode (None: no budget up to ``most``)."""
    for steps in range(1, most + 1):
        if task.is_truncated(step=steps):
            return steps
    return None


def _resolve(spec: str | os.PathLike[str] | ResolvedSpec | dict[str, Any], overrides: tuple[str, ...]) -> ResolvedSpec:
    if isinstance(spec, ResolvedSpec):
        return spec
    if isinstance(spec, dict):
        import yaml

        return load_spec_text(yaml.safe_dump(spec), file="<spec dict>", overrides=overrides)
    return load_spec(spec, overrides=overrides)


class PipelineEnv(gym.Env[np.ndarray, np.int64]):
    """The pipeline of a spec as a Gymnasium environment (the policy section is not used: the agent acts).

    Args:
        spec: a spec file, a :class:`ResolvedSpec`, or a spec as a dict.
        overrides: ``dotted.key=value`` overrides applied to the spec (one string is one override).
        render_mode: ``"rgb_array"`` returns the last camera image from :meth:`render`.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(self, spec: str | os.PathLike[str] | ResolvedSpec | dict[str, Any] | None = None, *,
                 overrides: tuple[str, ...] | list[str] | str = (), render_mode: str | None = None) -> None:
        if spec is None:
            raise InputError("a manipipe environment needs spec=...: a spec file, a spec as a dict or a ResolvedSpec, "
                             "e.g. gym.make(ID, spec='examples/SPEC.yaml', overrides=('seed=3',))")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        if isinstance(overrides, str):
            overrides = (overrides,)
        elif not isinstance(overrides, (list, tuple)) or not all(isinstance(o, str) for o in overrides):
            raise InputError(f"overrides must be a tuple of 'dotted.key=value' strings, got {overrides!r}")
        self.pipeline = Pipeline(_resolve(spec, tuple(overrides)))
        space = self.pipeline.representation.state_space
        self._dtype = np.min_scalar_type(max(int(space.high), 0)) if int(space.low) >= 0 else np.int64
        self.observation_space = spaces.Box(low=space.low, high=space.high, shape=space.shape, dtype=self._dtype)
        self.action_space = spaces.Discrete(self.pipeline.action_space.n)
        self.render_mode = render_mode
        self._goals: list[Goal] | None = None
        self._state: State | None = None
        self._goal: Goal | None = None
        self._observation: Observation | None = None
        self._steps = 0
        self._ended = False
        self.max_episode_steps = step_budget(self.pipeline.task)
        """The task's step budget (where it truncates an episode), or None when it has none."""

    def _info(self, state: State, record: StepRecord | None) -> dict[str, Any]:
        task = self.pipeline.task
        assert self._goal is not None
        n = self.pipeline.action_space.n
        valid = state.valid_actions
        mask = (np.ones(n, dtype=np.int8) if valid is None
                else np.asarray(valid, dtype=bool).reshape(-1).astype(np.int8))
        return {task.progress_metric: float(task.progress(state)), "step": self._steps, "goal": self._goal.name,
                "is_success": bool(task.is_success(state)), "action_mask": mask, **self._step_info(record)}

    def _step_info(self, record: StepRecord | None) -> dict[str, Any]:
        """What ``info`` reports of a step (``None``: at ``reset``, the same keys); subclasses add their task's."""
        if record is None:
            return {"void_grasp": False, "perception_failed": False, "fault": None, "metrics": {}}
        return {"void_grasp": record.void_grasp, "perception_failed": record.perception_failed, "fault": record.fault,
                "metrics": dict(record.metrics)}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None,
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: a seeded initial configuration and a goal (``options={"goal": index}`` to choose)."""
        super().reset(seed=seed)
        if self._goals is None:
            self._goals = self.pipeline.goals("train")
        unknown = sorted(str(key) for key in (options or {}) if key != "goal")
        if unknown:
            raise InputError(f"reset(options=...): unknown option(s) {', '.join(unknown)}; valid: goal "
                             f"(an index 0..{len(self._goals) - 1} or a goal name)")
        if options and "goal" in options:
            index = self._goal_index(options["goal"])
        else:
            index = int(self.np_random.integers(len(self._goals)))
        self._goal = self._goals[index]
        scenario = Scenario(name=f"gym-{index}", goal=self._goal, seed=int(self.np_random.integers(2**31 - 1)))
        self._observation, _, self._state = self.pipeline.reset(scenario)
        self._steps = 0
        self._ended = False
        return self._state.values.astype(self._dtype), self._info(self._state, None)

    def _goal_index(self, goal: object) -> int:
        """The index of ``options["goal"]``: an index into the goal set or a goal's name."""
        assert self._goals is not None
        names = [g.name for g in self._goals]
        if isinstance(goal, str) and goal in names:
            return names.index(goal)
        if isinstance(goal, (int, np.integer)) and not isinstance(goal, bool) and 0 <= int(goal) < len(names):
            return int(goal)
        shown = ", ".join(names[:8]) + (", ..." if len(names) > 8 else "")
        raise InputError(f"reset(options={{'goal': {goal!r}}}): the goal is an index 0..{len(names) - 1} or a goal "
                         f"name ({shown})")

    def step(self, action: np.int64) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Execute ``action`` through the spec's pipeline; return the new state values and the task's reward."""
        if self._state is None or self._goal is None:
            raise InputError("call reset() before step()")
        if self._ended:
            raise InputError("the episode has ended (terminated or truncated): call reset() before step()")
        if not self.action_space.contains(action):
            raise InputError(f"action {action!r} is outside Discrete({self.pipeline.action_space.n})")
        observation, _, next_state, record = self.pipeline.act(self._state, int(action), self._goal, step=self._steps)
        self._steps += 1
        if observation.images:
            self._observation = observation
        self._state = next_state
        self._ended = bool(record.terminated or record.truncated)
        info = self._info(next_state, record)
        return (next_state.values.astype(self._dtype), float(record.reward), bool(record.terminated),
                bool(record.truncated), info)

    def render(self) -> np.ndarray | None:
        """The last camera image (``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array" or self._observation is None or not self._observation.images:
            return None
        return self._observation.image().rgb

    def close(self) -> None:
        """Close the pipeline (scene, renderer, components)."""
        self.pipeline.close()


def make(env_class: type[PipelineEnv], **kwargs: Any) -> gym.Env[np.ndarray, np.int64]:
    """``env_class(**kwargs)`` inside Gymnasium's ``TimeLimit`` at the task's step budget (an entry point's body).

    The budget is the spec's (a task param), so it cannot be in the registered ``EnvSpec``; a
    ``max_episode_steps`` given to ``gym.make`` adds Gymnasium's own ``TimeLimit`` outside this one
    and can only end episodes sooner.
    """
    from gymnasium.wrappers import TimeLimit

    env = env_class(**kwargs)
    if env.max_episode_steps is None:
        return env
    return TimeLimit(env, max_episode_steps=env.max_episode_steps)

