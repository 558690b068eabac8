"""The generic decision step and the one episode loop every protocol runs.

One decision step (:meth:`DecisionStep.act`): the representation maps the policy's action to a
grasp target, the release rule gives the release target, the task executes the decision as a
sequence of motion primitives on the scene (and waits for the scene if it wants to), perception
hears what the action did (:class:`ActionOutcome`), the scene is observed and perceived, the
task computes the reward from the states and the primitives' results and its declared metrics.
Perception failures, void grasps and simulator faults are recorded in the step, never raised.

One episode loop (:func:`run_episode`): training and evaluation differ only in their
:class:`EpisodeControl` (who acts, when the episode stops, what is learned).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import InputError
from .interfaces import GraspPolicy, MotionPrimitive, Perception, Planner, ReleaseRule, Scene, ShapeRepresentation, Task
from .seeding import spawn_rng, spawn_seed
from .types import (
    ActionOutcome,
    Goal,
    GraspTarget,
    Observation,
    Percept,
    PrimitiveResult,
    ReleaseTarget,
    Scenario,
    State,
    Transition,
)

__all__ = ["DecisionStep", "EpisodeControl", "EpisodeResult", "Frame", "StepRecord", "run_episode",
           "thumbnail_frame"]


@dataclass
class StepRecord:
    """Everything that happened in one decision step (what ``metrics.jsonl`` stores per transition).

    ``metrics`` holds the task's declared per-step metrics; ``results`` each primitive the task
    ran, by name, and ``primitive_names`` the primitives the task uses (each is reported, ``None``
    when it did not run).
    """

    step: int
    action: int
    cell: tuple[int, ...]
    reward: float
    metrics: dict[str, float]
    void_grasp: bool
    perception_failed: bool
    fault: str | None
    terminated: bool
    truncated: bool
    grasp: GraspTarget
    release: ReleaseTarget
    results: Mapping[str, PrimitiveResult]
    sim_time: float
    wall_time: float
    primitive_names: tuple[str, ...] = ()
    policy: str = ""
    learn_metrics: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """A JSON-able summary of the step."""
        def point(p: np.ndarray | None) -> list[float] | None:
            return None if p is None else [round(float(x), 6) for x in p]

        names = list(self.primitive_names) + [n for n in self.results if n not in self.primitive_names]
        primitives = {name: None if name not in self.results else self.results[name].failure or "ok" for name in names}
        return {
            "step": self.step, "action": self.action, "cell": list(self.cell), "reward": self.reward,
            **self.metrics, "void_grasp": self.void_grasp,
            "perception_failed": self.perception_failed, "fault": self.fault, "terminated": self.terminated,
            "truncated": self.truncated, "grasp_px": point(self.grasp.pixel), "grasp_world": point(self.grasp.world),
            "release_px": point(self.release.pixel), "release_world": point(self.release.world),
            "release_rotation": self.release.rotation, **primitives, "sim_time": self.sim_time,
            "wall_time": self.wall_time, "policy": self.policy,
            **{f"learn_{k}": v for k, v in self.learn_metrics.items()},
        }


@dataclass
class Frame:
    """What an episode looked like at one step, for figures: image, state, grasp and release pixels."""

    rgb: np.ndarray
    grid: np.ndarray
    grasp_px: np.ndarray | None = None
    release_px: np.ndarray | None = None
    q_values: np.ndarray | None = None
    """The policy's action values shaped like the state (a Q-value map) when it has them."""
    mask: np.ndarray | None = None
    """The perceived binary mask at the thumbnail's size."""
    action_cell: tuple[int, int] | None = None
    """The cell (row, col) chosen in this frame's state."""


@dataclass
class EpisodeResult:
    """One episode: its scenario, steps, outcome and (optionally) frames for figures.

    ``final_progress`` is the task's :meth:`~manipipe.core.interfaces.task.Task.progress` of the
    last state, reported as ``final_<progress_name>``.
    """

    scenario: Scenario
    steps: list[StepRecord]
    success: bool
    steps_to_success: int | None
    final_progress: float
    failure: str | None
    frames: list[Frame] = field(default_factory=list)
    progress_name: str = "progress"

    def to_json(self) -> dict[str, Any]:
        """A JSON-able summary of the episode."""
        return {
            "scenario": self.scenario.name, "goal": self.scenario.goal.name, "seed": self.scenario.seed,
            "steps": len(self.steps), "success": self.success, "steps_to_success": self.steps_to_success,
            f"final_{self.progress_name}": self.final_progress, "failure": self.failure,
            "void_grasps": sum(s.void_grasp for s in self.steps),
            "perception_failures": sum(s.perception_failed for s in self.steps),
            "faults": sum(s.fault is not None for s in self.steps),
            "return": float(sum(s.reward for s in self.steps)),
        }


class DecisionStep:
    """Reset and step the scene for one pipeline: the narrow protocol episodes and transition models use.

    Args:
        scene: returns the live scene (built on first use by the pipeline).
        perception, representation, release, task, primitives, planner: the pipeline's components.
        perception_rng: the seeded stream perception draws from (saved and restored by checkpoints
            and transition models). Every :meth:`reset` and :meth:`retarget` restarts it from the
            scenario's seed, as it reseeds the planner: what an episode perceives depends on its
            scenario only, not on the episodes before it (so evaluation episodes can run in any
            order, in any process).
    """

    def __init__(self, *, scene: Callable[[], Scene], perception: Perception, representation: ShapeRepresentation,
                 release: ReleaseRule, task: Task, primitives: Mapping[str, MotionPrimitive],
                 planner: Planner | None, perception_rng: np.random.Generator) -> None:
        self._scene = scene
        self.perception = perception
        self.representation = representation
        self.release_rule = release
        self.task = task
        self.primitives = dict(primitives)
        self.planner = planner
        self.perception_rng = perception_rng
        self.goal: Goal | None = None
        """The goal of the episode in progress (set by :meth:`reset`)."""

    @property
    def scene(self) -> Scene:
        """The live scene."""
        return self._scene()

    def perceive(self, observation: Observation, goal: Goal) -> tuple[Percept, State]:
        """Perceive an observation and build the state for ``goal``."""
        percept = self.perception.perceive(observation, rng=self.perception_rng)
        return percept, self.representation.represent(percept, goal=goal, observation=observation)

    def _reseed(self, scenario: Scenario) -> None:
        """Restart the planner's and perception's streams from ``scenario``'s seed (its episode depends on it only)."""
        if self.planner is not None:
            self.planner.reseed(spawn_seed(scenario.seed, "planner"))
        self.perception_rng.bit_generator.state = spawn_rng(scenario.seed, "perception").bit_generator.state

    def reset(self, scenario: Scenario) -> tuple[Observation, Percept, State]:
        """Reset the scene to ``scenario`` and return the first observation, percept and state."""
        scene = self.scene
        self._reseed(scenario)
        observation = scene.reset(seed=scenario.seed, scenario=scenario)
        started = self.task.start_episode(scene=scene, scenario=scenario)
        if started is not None:
            observation = with_controller(scene.observe(), started.controller)
        self.goal = scenario.goal
        self.perception.begin_episode()
        percept, state = self.perceive(observation, scenario.goal)
        return observation, percept, state

    def retarget(self, scenario: Scenario) -> tuple[Observation, Percept, State]:
        """Start ``scenario``'s goal on the scene as it lies (no reset): the first observation, percept and state.

        Training changes the goal this way when it keeps the scene (``train.keep_scene``): a new goal,
        the world as the last one left it (and perception keeps what the last goal's actions taught it).
        """
        scene = self.scene
        self._reseed(scenario)
        observation = scene.observe()
        self.goal = scenario.goal
        percept, state = self.perceive(observation, scenario.goal)
        return observation, percept, state

    def act(self, state: State, action: int, goal: Goal | None = None, *, step: int = 0,
            ) -> tuple[Observation, Percept, State, StepRecord]:
        """Execute ``action`` in ``state`` for ``goal`` (the episode's by default): primitives, observe, reward.

        Raises:
            InputError: no goal is given and no episode was reset.
        """
        goal = goal if goal is not None else self.goal
        if goal is None:
            raise InputError("act() before reset(): no goal to act for")
        started = time.perf_counter()
        scene, task = self.scene, self.task
        grasp = self.representation.grasp_target(state, action)
        release = self.release_rule.release(state=state, grasp=grasp)
        execution = task.execute(state=state, grasp=grasp, release=release, scene=scene, primitives=self.primitives,
                                 planner=self.planner)
        fault = execution.fault
        health = scene.health()
        if fault is None and not health.ok:
            fault = health.reason
        results = dict(execution.results)
        void_pick = any(r.failure == "void_grasp" for r in results.values())
        if fault is None:  # what the robot knows its action did, before it looks again
            self.perception.observe_outcome(ActionOutcome(
                grasp=grasp, release=release, results=results, void_grasp=void_pick,
                completed=bool(results) and all(r.success for r in results.values())))
        if fault is not None:
            # The scene is reset by the next episode; report this step as failed with the reason.
            observation = Observation()
            percept = Percept(found=False, reason=f"simulator fault: {fault}")
            next_state = state
            reward = 0.0
        else:
            observation = with_controller(scene.observe(), execution.controller)
            percept, next_state = self.perceive(observation, goal)
            reward = task.reward(state=state, action=action, next_state=next_state, results=results)
        metrics = task.metrics(state=state, next_state=next_state, results=results)
        terminated = fault is None and task.is_terminal(next_state)
        truncated = fault is not None or (not terminated and task.is_truncated(step=step + 1))
        void = void_pick or (grasp.void and not results)
        record = StepRecord(
            step=step, action=action, cell=grasp.cell, reward=reward, metrics=metrics, void_grasp=void,
            perception_failed=not percept.found, fault=fault, terminated=terminated, truncated=truncated,
            grasp=grasp, release=release, results=results, sim_time=execution.sim_time,
            wall_time=time.perf_counter() - started, primitive_names=task.required_primitives,
        )
        return observation, percept, next_state, record


def with_controller(observation: Observation, controller: Mapping[str, Any]) -> Observation:
    """``observation`` carrying the robot controller's report (unchanged when it reports nothing)."""
    return dataclasses.replace(observation, controller=dict(controller)) if controller else observation


class EpisodeControl:
    """How an episode is run: who acts, how far, when it stops and what is learned (evaluation's by default).

    Args:
        policy: the acting policy.
        explore: whether it explores (evaluation is greedy).
        limit: the most steps of the episode.
    """

    def __init__(self, policy: GraspPolicy, *, explore: bool = False, limit: int = 10**9) -> None:
        self.policy = policy
        self.exploring = explore
        self.limit = limit

    def actor(self, step: int) -> GraspPolicy:
        """The policy that acts at ``step`` of the episode."""
        del step
        return self.policy

    def explore(self, actor: GraspPolicy) -> bool:
        """Whether ``actor`` explores when it chooses."""
        del actor
        return self.exploring

    def needs_next_action(self) -> bool:
        """Whether the action in the last state is chosen even when the episode is cut there (SARSA learns it)."""
        return False

    def done(self, record: StepRecord, *, step: int, next_state: State) -> bool:
        """Whether the episode ends after ``record`` (reaching ``next_state``); marks it truncated at the limit."""
        del next_state
        if step + 1 >= self.limit and not record.terminated:
            record.truncated = True
        return record.terminated or record.truncated

    def learn(self, *, step: int, state: State, action: int, record: StepRecord, next_state: State,
              next_action: int | None, planned: list[Any]) -> None:
        """Learn from the step (nothing by default)."""
        del step, state, action, record, next_state, next_action, planned


def run_episode(stepper: DecisionStep, scenario: Scenario, control: EpisodeControl, *, rng: np.random.Generator,
                keep_frames: bool = False, on_step: Callable[[StepRecord], None] | None = None,
                keep_scene: bool = False) -> EpisodeResult:
    """Run one episode of ``scenario`` as ``control`` says; the acting policies draw from ``rng``.

    Each step: the actor's action is executed, ``control`` says whether the episode is done, the
    next action is chosen (SARSA learns from it; also where the episode is cut rather than ended when
    ``control.needs_next_action()``), ``control`` learns, ``on_step`` hears of it. With ``keep_scene``
    the scene is not reset: the scenario's goal starts on the scene as it lies.
    """
    task = stepper.task
    observation, percept, state = stepper.retarget(scenario) if keep_scene else stepper.reset(scenario)
    steps: list[StepRecord] = []
    frames: list[Frame] = []
    failure: str | None = None
    actor = control.actor(0)
    action = actor.act(state, rng=rng, explore=control.explore(actor))
    planned = list(actor.planned)
    for step in range(control.limit):
        rgb = observation.image().rgb if keep_frames else None
        mask = percept.mask
        q_values = actor.action_values(state) if keep_frames else None
        observation, percept, next_state, record = stepper.act(state, action, step=step)
        record.policy = actor.registry_name
        done = control.done(record, step=step, next_state=next_state)
        next_actor: GraspPolicy | None = None
        next_action: int | None = None
        next_planned: list[Any] = []
        if not done or (not record.terminated and record.fault is None and control.needs_next_action()):
            # the action actually taken next (SARSA learns from it)
            next_actor = control.actor(step + 1)
            next_action = next_actor.act(next_state, rng=rng, explore=control.explore(next_actor))
            next_planned = list(next_actor.planned)
        control.learn(step=step, state=state, action=action, record=record, next_state=next_state,
                      next_action=next_action, planned=planned)
        if keep_frames and rgb is not None:
            frames.append(thumbnail_frame(rgb, state.values, record.grasp.pixel, record.release.pixel,
                                          mask=mask, q_values=q_values, action_cell=record.grasp.cell))
        steps.append(record)
        if on_step is not None:
            on_step(record)
        state = next_state
        if record.fault is not None:
            failure = "simulator_fault"
        if done:
            break
        assert next_actor is not None and next_action is not None
        actor, action, planned = next_actor, next_action, next_planned
    if keep_frames and observation.images:
        frames.append(thumbnail_frame(observation.image().rgb, state.values, None, None, mask=percept.mask))
    success = bool(steps) and steps[-1].terminated and task.is_success(state)
    if not success and failure is None and steps:
        last = steps[-1]
        if last.terminated:  # ended unsolved: the first failed primitive of the last step says why
            failure = next((r.failure for r in last.results.values() if r.failure), None) or "ended"
        else:
            failure = "perception" if last.perception_failed else "max_steps"
    return EpisodeResult(scenario=scenario, steps=steps, success=success,
                         steps_to_success=len(steps) if success else None, final_progress=task.progress(state),
                         failure=None if success else failure, frames=frames, progress_name=task.progress_metric)


def learn_transition(learner: GraspPolicy, *, state: State, action: int, record: StepRecord, next_state: State,
                     next_action: int | None, terminated: bool, truncated: bool, info: Mapping[str, Any],
                     updates: int = 1) -> None:
    """Give ``learner`` the step as a :class:`Transition` (not when the step faulted); its metrics go in the record."""
    if record.fault is None:
        record.learn_metrics = learner.learn(Transition(
            state=state, action=action, reward=record.reward, next_state=next_state, terminated=terminated,
            truncated=truncated, next_action=next_action, info=dict(info)), updates=updates)


THUMBNAIL_WIDTH = 320


def thumbnail_frame(rgb: np.ndarray, grid: np.ndarray, grasp_px: np.ndarray | None,
                    release_px: np.ndarray | None, *, mask: np.ndarray | None = None,
                    q_values: np.ndarray | None = None, action_cell: tuple[int, ...] | None = None) -> Frame:
    """A figure frame with the image (and mask) subsampled to at most :data:`THUMBNAIL_WIDTH` px wide."""
    stride = max(1, int(np.ceil(rgb.shape[1] / THUMBNAIL_WIDTH)))
    small_mask = None if mask is None or mask.shape[:2] != rgb.shape[:2] else np.array(mask[::stride, ::stride],
                                                                                        dtype=bool)
    q_map = None
    if q_values is not None and np.size(q_values) == np.size(grid):  # action values that map onto the state's cells
        q_map = np.array(q_values, dtype=float).reshape(np.shape(grid))
    cell = None if action_cell is None or len(action_cell) != 2 else (int(action_cell[0]), int(action_cell[1]))

    def scaled(p: np.ndarray | None) -> np.ndarray | None:
        return None if p is None else np.asarray(p, dtype=float) / stride

    return Frame(rgb=np.ascontiguousarray(rgb[::stride, ::stride]), grid=np.array(grid),
                 grasp_px=scaled(grasp_px), release_px=scaled(release_px), q_values=q_map, mask=small_mask,
                 action_cell=cell)
