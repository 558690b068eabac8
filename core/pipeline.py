"""A spec's components, built and wired around one live scene.

:class:`Pipeline` builds every component a spec names, lends planning policies the simulator as
a transition model, makes the task's goals per seeded stream, and runs steps and episodes through
one :class:`~manipipe.core.episode.DecisionStep` (the generic loop of :mod:`manipipe.core.episode`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from .episode import DecisionStep, EpisodeControl, EpisodeResult, Frame, StepRecord, run_episode, thumbnail_frame
from .errors import InputError
from .interfaces import (
    GraspPolicy,
    MotionPrimitive,
    Perception,
    Planner,
    ReleaseRule,
    Scene,
    ShapeRepresentation,
    Simulator,
    Task,
)
from .seeding import spawn_rng, spawn_seed
from .spec import ResolvedSpec
from .types import Goal, Observation, Percept, Scenario, State

__all__ = ["EpisodeResult", "Frame", "Pipeline", "StepRecord", "thumbnail_frame"]


class Pipeline:
    """Every component of a spec, built and wired, around one live scene."""

    def __init__(self, resolved: ResolvedSpec) -> None:
        from manipipe.registry import get_registry

        self.resolved = resolved
        spec = resolved.spec
        self.seed = spec.seed
        registry = get_registry(block=resolved.block)
        missing = [s for s in ("simulator", "perception", "representation", "policy", "release", "task")
                   if getattr(spec, s) is None]
        if missing:
            raise InputError(f"{resolved.file}: a pipeline needs the section(s) {', '.join(missing)}")

        def build(section: str, kind: str, name: str, **context: Any) -> Any:
            return registry.build(kind, name, resolved.configs[section], **context)

        assert spec.simulator and spec.perception and spec.representation and spec.policy
        assert spec.release and spec.task
        self.registry = registry
        self.simulator: Simulator = build("simulator", "simulator", spec.simulator.plugin)
        self.perception: Perception = build("perception", "perception", spec.perception.plugin)
        self.representation: ShapeRepresentation = build("representation", "representation",
                                                         spec.representation.plugin)
        self.action_space = self.representation.action_space
        self.policy: GraspPolicy = build("policy", "policy", spec.policy.plugin, action_space=self.action_space)
        self.policy.reseed(spawn_seed(self.seed, "policy", spec.policy.plugin))
        self.release_rule: ReleaseRule = build("release", "release", spec.release.plugin)
        self.task: Task = build("task", "task", spec.task.plugin)
        self.planner: Planner | None = (
            build("planner", "planner", spec.planner.plugin) if spec.planner is not None else None
        )
        self.primitives: dict[str, MotionPrimitive] = {}
        if spec.primitives:
            for index, component in enumerate(spec.primitives):
                built: MotionPrimitive = build(f"primitives[{index}]", "primitive", component.plugin)
                self.primitives[built.action] = built
        else:
            for name in self.task.required_primitives:
                default = registry.build("primitive", name, {})
                assert isinstance(default, MotionPrimitive)
                self.primitives[default.action] = default
        for needed in self.task.required_primitives:
            if needed not in self.primitives:
                raise InputError(f"{resolved.file}: primitives: the task '{spec.task.plugin}' needs a '{needed}' "
                                 "primitive")
        self._scene: Scene | None = None
        self._goals: dict[str, list[Goal]] = {}
        self.stepper = DecisionStep(scene=lambda: self.scene, perception=self.perception,
                                    representation=self.representation, release=self.release_rule, task=self.task,
                                    primitives=self.primitives, planner=self.planner,
                                    perception_rng=spawn_rng(self.seed, "perception"))
        self._lend_model(self.policy)

    @property
    def scene(self) -> Scene:
        """The live scene (built on first use)."""
        if self._scene is None:
            seed = spawn_seed(self.seed, "scene")
            self._scene = self.simulator.create_scene(self.task.scene_description(seed=seed), seed=seed)
        return self._scene

    def goals(self, stream: str = "train") -> list[Goal]:
        """The task's goals placed with the seeded stream ``stream`` (training and evaluation differ).

        Computed once per stream (settling the targets resets the scene once per goal) and reused.
        """
        if stream not in self._goals:
            self._goals[stream] = self._make_goals(stream)
        return list(self._goals[stream])

    def _make_goals(self, stream: str) -> list[Goal]:
        context = dataclasses.replace(self.scene.goal_context(), perception=self.perception, scene=self.scene,
                                      seed=self.seed, stream=stream)
        return self.task.goals(context=context, rng=spawn_rng(self.seed, "goals", stream))

    @property
    def perception_rng(self) -> np.random.Generator:
        """The seeded stream perception draws from (checkpoints save and restore its state)."""
        return self.stepper.perception_rng

    def build_policy(self, name: str) -> GraspPolicy:
        """Another policy (a baseline or the demonstrator) for the same action space."""
        policy = self.registry.build("policy", name, {}, action_space=self.action_space)
        assert isinstance(policy, GraspPolicy)
        policy.reseed(spawn_seed(self.seed, "policy", name))
        self._lend_model(policy)
        return policy

    def _lend_model(self, policy: GraspPolicy) -> None:
        """Lend a planning policy the simulator as its transition model."""
        if policy.uses_model:
            from .simulated_model import SimulatedTransitionModel

            policy.bind_model(SimulatedTransitionModel(self.stepper))

    # ------------------------------------------------------------------ one step
    def perceive(self, observation: Observation, goal: Goal) -> tuple[Percept, State]:
        """Perceive an observation and build the state for ``goal``."""
        return self.stepper.perceive(observation, goal)

    def reset(self, scenario: Scenario) -> tuple[Observation, Percept, State]:
        """Reset the scene to ``scenario`` and return the first observation, percept and state."""
        return self.stepper.reset(scenario)

    def act(self, state: State, action: int, goal: Goal | None = None, *, step: int = 0,
            ) -> tuple[Observation, Percept, State, StepRecord]:
        """Execute ``action`` in ``state`` (see :meth:`DecisionStep.act`)."""
        return self.stepper.act(state, action, goal, step=step)

    # ------------------------------------------------------------------ episodes
    def run_episode(
        self,
        scenario: Scenario,
        *,
        policy: GraspPolicy | None = None,
        rng: np.random.Generator,
        explore: bool = False,
        max_steps: int | None = None,
        keep_frames: bool = False,
        on_step: Callable[[StepRecord], None] | None = None,
    ) -> EpisodeResult:
        """Run ``policy`` (the pipeline's by default) on ``scenario`` until success or ``max_steps``."""
        control = EpisodeControl(policy or self.policy, explore=explore,
                                 limit=max_steps if max_steps is not None else 10**9)
        return run_episode(self.stepper, scenario, control, rng=rng, keep_frames=keep_frames, on_step=on_step)

    def close(self) -> None:
        """Close the scene and every component."""
        if self._scene is not None:
            self._scene.close()
            self._scene = None
        for component in (self.simulator, self.perception, self.representation, self.policy, self.release_rule,
                          self.task, self.planner, *self.primitives.values()):
            if component is not None:
                component.close()
