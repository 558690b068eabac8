"""The closed perceive -> decide -> act loop, built from a spec.

One decision step: observe -> perceive -> represent (with the goal) -> policy -> grasp cell ->
grasp point -> release rule -> pick and drop primitives -> settle -> observe -> reward (Eq. 3) ->
a :class:`~manipipe.core.types.Transition` back to the policy. Perception failures, void grasps
and simulator faults are recorded in the step, never raised.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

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
from .types import (
    Goal,
    GraspTarget,
    Observation,
    Percept,
    Pose,
    PrimitiveResult,
    ReleaseTarget,
    Scenario,
    ShapeGoal,
    State,
    Transition,
)

DEFAULT_PRIMITIVES = ("pick", "drop")
SETTLE_TIME = 2.0


@dataclass
class StepRecord:
    """Everything that happened in one decision step (what ``metrics.jsonl`` stores per transition)."""

    step: int
    action: int
    cell: tuple[int, ...]
    reward: float
    rho_before: float
    rho_after: float
    void_grasp: bool
    perception_failed: bool
    fault: str | None
    terminated: bool
    truncated: bool
    grasp: GraspTarget
    release: ReleaseTarget
    pick: PrimitiveResult | None
    drop: PrimitiveResult | None
    sim_time: float
    wall_time: float
    policy: str = ""
    learn_metrics: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """A JSON-able summary of the step."""
        def point(p: np.ndarray | None) -> list[float] | None:
            return None if p is None else [round(float(x), 6) for x in p]

        return {
            "step": self.step, "action": self.action, "cell": list(self.cell), "reward": self.reward,
            "rho_before": self.rho_before, "rho_after": self.rho_after, "void_grasp": self.void_grasp,
            "perception_failed": self.perception_failed, "fault": self.fault, "terminated": self.terminated,
            "truncated": self.truncated, "grasp_px": point(self.grasp.pixel), "grasp_world": point(self.grasp.world),
            "release_px": point(self.release.pixel), "release_world": point(self.release.world),
            "release_rotation": self.release.rotation, "pick": None if self.pick is None else self.pick.failure or "ok",
            "drop": None if self.drop is None else self.drop.failure or "ok", "sim_time": self.sim_time,
            "wall_time": self.wall_time, "policy": self.policy,
            **{f"learn_{k}": v for k, v in self.learn_metrics.items()},
        }


@dataclass
class Frame:
    """What an episode looked like at one step, for figures: image, state grid, grasp and release pixels."""

    rgb: np.ndarray
    grid: np.ndarray
    grasp_px: np.ndarray | None = None
    release_px: np.ndarray | None = None
    q_values: np.ndarray | None = None
    """The policy's Q-value map over the grid (rows x cols) when it has one (the DQN's phi_Q(s_t))."""
    mask: np.ndarray | None = None
    """The perceived binary rope mask at the thumbnail's size, for the paper's binarized Fig. 7-8 sequences."""
    action_cell: tuple[int, int] | None = None
    """The grasp cell (row, col) chosen in this frame's state (the argmax of ``q_values`` when greedy)."""


@dataclass
class EpisodeResult:
    """One episode: its scenario, steps, outcome and (optionally) frames for figures."""

    scenario: Scenario
    steps: list[StepRecord]
    success: bool
    steps_to_success: int | None
    final_rho: float
    failure: str | None
    frames: list[Frame] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        """A JSON-able summary of the episode."""
        return {
            "scenario": self.scenario.name, "goal": self.scenario.goal.name, "seed": self.scenario.seed,
            "steps": len(self.steps), "success": self.success, "steps_to_success": self.steps_to_success,
            "final_rho": self.final_rho, "failure": self.failure,
            "void_grasps": sum(s.void_grasp for s in self.steps),
            "perception_failures": sum(s.perception_failed for s in self.steps),
            "faults": sum(s.fault is not None for s in self.steps),
            "return": float(sum(s.reward for s in self.steps)),
        }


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
        self._lend_model(self.policy)
        self.release_rule: ReleaseRule = build("release", "release", spec.release.plugin)
        self.task: Task = build("task", "task", spec.task.plugin)
        self.planner: Planner | None = (
            build("planner", "planner", spec.planner.plugin) if spec.planner is not None else None
        )
        self.primitives: dict[str, MotionPrimitive] = {}
        if spec.primitives:
            for index, component in enumerate(spec.primitives):
                built: MotionPrimitive = build(f"primitives.{index}", "primitive", component.plugin)
                self.primitives[built.action] = built
        else:
            for name in DEFAULT_PRIMITIVES:
                default = registry.build("primitive", name, {})
                assert isinstance(default, MotionPrimitive)
                self.primitives[default.action] = default
        for needed in DEFAULT_PRIMITIVES:
            if needed not in self.primitives:
                raise InputError(f"{resolved.file}: primitives: the rope pipeline needs a '{needed}' primitive")
        self.perception_rng = spawn_rng(self.seed, "perception")
        self._scene: Scene | None = None
        self._goals: dict[str, list[Goal]] = {}

    @property
    def scene(self) -> Scene:
        """The live scene (built on first use)."""
        if self._scene is None:
            self._scene = self.simulator.create_scene(seed=spawn_seed(self.seed, "scene"))
        return self._scene

    def goals(self, stream: str = "train") -> list[Goal]:
        """The task's goals placed with the seeded stream ``stream`` (training and evaluation differ).

        Computed once per stream (settling the targets resets the scene once per goal) and reused.
        """
        if stream not in self._goals:
            self._goals[stream] = self._make_goals(stream)
        return list(self._goals[stream])

    def _make_goals(self, stream: str) -> list[Goal]:
        context = self.scene.goal_context()
        context = type(context)(rope_length=context.rope_length, workspace=context.workspace, camera=context.camera,
                                table_height=context.table_height, perception=self.perception)
        goals = self.task.goals(context=context, rng=spawn_rng(self.seed, "goals", stream))
        if getattr(self.task.config, "settle_targets", False):
            goals = [self.settled_goal(goal, seed=spawn_seed(self.seed, "settle", stream, index))
                     for index, goal in enumerate(goals)]
        return goals

    def settled_goal(self, goal: Goal, *, seed: int) -> Goal:
        """``goal`` as the simulated rope holds it: laid out in that shape, settled, its vertices read back.

        With the task's ``target_grid: perceived`` the goal also keeps the perceived mask of that image
        (the target grid ``M*`` is then what the camera sees of a rope in the target). A goal that is
        not a :class:`ShapeGoal`, or one the scene cannot lay the rope out in, is returned as it is.
        """
        if not isinstance(goal, ShapeGoal):
            return goal
        try:
            observation = self.scene.reset(seed=seed, scenario=Scenario(name=f"target-{goal.name}", goal=goal,
                                                                         initial=goal, seed=seed))
        except InputError:  # a shape this scene cannot lay out (e.g. too few segments for it): keep it as drawn
            return goal
        truth = observation.ground_truth
        if truth is None or truth.rope_vertices is None:
            return goal
        from .dlo.path import resample_path

        points = resample_path(np.asarray(truth.rope_vertices, dtype=np.float64)[:, : goal.points.shape[1]],
                               len(goal.points))
        mask = None
        if getattr(self.task.config, "target_grid", "drawn") == "perceived" and observation.images:
            percept = self.perception.perceive(observation, rng=spawn_rng(seed, "target-perception"))
            if percept.found and percept.mask is not None:
                mask = np.asarray(percept.mask, dtype=bool)
        return ShapeGoal(name=goal.name, points=points, family=goal.family, mask=mask)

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

            policy.bind_model(SimulatedTransitionModel(self))

    # ------------------------------------------------------------------ one step
    def perceive(self, observation: Observation, goal: Goal) -> tuple[Percept, State]:
        """Perceive an observation and build the state for ``goal``."""
        percept = self.perception.perceive(observation, rng=self.perception_rng)
        return percept, self.representation.represent(percept, goal=goal, observation=observation)

    def reset(self, scenario: Scenario) -> tuple[Observation, Percept, State]:
        """Reset the scene to ``scenario`` and return the first observation, percept and state."""
        observation = self.scene.reset(seed=scenario.seed, scenario=scenario)
        percept, state = self.perceive(observation, scenario.goal)
        return observation, percept, state

    def act(self, state: State, action: int, goal: Goal, *, step: int = 0,
            ) -> tuple[Observation, Percept, State, StepRecord]:
        """Execute grasp ``action`` in ``state``: pick, drop, settle, observe, reward."""
        started = time.perf_counter()
        scene = self.scene
        robot = scene.robot
        grasp = self.representation.grasp_target(state, action)
        release = self.release_rule.release(state=state, grasp=grasp)
        pick: PrimitiveResult | None = None
        drop: PrimitiveResult | None = None
        fault: str | None = None
        sim_time = 0.0
        if grasp.world is not None:
            pick = self.primitives["pick"].execute(
                robot=robot, target=_table_pose(grasp.world, grasp.angle), planner=self.planner)
            sim_time += pick.sim_time
            if pick.failure == "simulator_fault":
                fault = pick.message or "simulator fault during pick"
            elif pick.success and release.world is not None:
                drop = self.primitives["drop"].execute(
                    robot=robot, target=_table_pose(release.world, grasp.angle + release.rotation),
                    planner=self.planner)
                sim_time += drop.sim_time
                if drop.failure == "simulator_fault":
                    fault = drop.message or "simulator fault during drop"
        robot.open_gripper()
        if fault is None:
            home = robot.go_home()
            sim_time += home.sim_time
            sim_time += scene.settle(max_time=SETTLE_TIME)
        health = scene.health()
        if fault is None and not health.ok:
            fault = health.reason
        if fault is not None:
            # The scene is reset by the next episode; report this step as failed with the reason.
            observation = Observation()
            percept = Percept(found=False, reason=f"simulator fault: {fault}")
            next_state = state
            reward = 0.0
        else:
            observation = scene.observe()
            percept, next_state = self.perceive(observation, state_goal(state))
            reward = self.task.reward(state=state, action=action, next_state=next_state)
        rho_before, rho_after = _overlap(state), _overlap(next_state)
        terminated = fault is None and self.task.is_success(next_state)
        truncated = fault is not None or (not terminated and self.task.is_truncated(step=step + 1))
        record = StepRecord(
            step=step, action=action, cell=grasp.cell, reward=reward, rho_before=rho_before, rho_after=rho_after,
            void_grasp=(pick is not None and pick.failure == "void_grasp") or (grasp.void and pick is None),
            perception_failed=not percept.found, fault=fault, terminated=terminated, truncated=truncated,
            grasp=grasp, release=release, pick=pick, drop=drop, sim_time=sim_time,
            wall_time=time.perf_counter() - started,
        )
        return observation, percept, next_state, record

    # ------------------------------------------------------------------ episodes
    def run_episode(
        self,
        scenario: Scenario,
        *,
        policy: GraspPolicy | None = None,
        rng: np.random.Generator,
        explore: bool = False,
        learner: GraspPolicy | None = None,
        max_steps: int | None = None,
        stop_at: float | None = None,
        keep_frames: bool = False,
        on_step: Callable[[StepRecord], None] | None = None,
    ) -> EpisodeResult:
        """Run ``policy`` (the pipeline's by default) on ``scenario`` until success, ``stop_at`` or ``max_steps``.

        ``learner`` (often the acting policy itself) learns from every transition; SARSA gets the
        next action the acting policy takes.
        """
        policy = policy or self.policy
        observation, percept, state = self.reset(scenario)
        steps: list[StepRecord] = []
        frames: list[Frame] = []
        limit = max_steps if max_steps is not None else 10**9
        failure: str | None = None
        action = policy.act(state, rng=rng, explore=explore)
        for step in range(limit):
            rgb = observation.image().rgb if keep_frames else None
            mask = percept.mask
            q_values = policy.action_values(state) if keep_frames else None
            observation, percept, next_state, record = self.act(state, action, scenario.goal, step=step)
            record.policy = policy.registry_name
            if stop_at is not None and not record.terminated and record.rho_after >= stop_at:
                record.terminated = True
            if step + 1 >= limit and not record.terminated:
                record.truncated = True
            done = record.terminated or record.truncated
            next_action = None if done else policy.act(next_state, rng=rng, explore=explore)
            if learner is not None and record.fault is None:
                record.learn_metrics = learner.learn(Transition(
                    state=state, action=action, reward=record.reward, next_state=next_state,
                    terminated=record.terminated, truncated=record.truncated, next_action=next_action,
                    info={"void_grasp": record.void_grasp, "perception_failed": record.perception_failed}))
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
            assert next_action is not None
            action = next_action
        if keep_frames and observation.images:
            frames.append(thumbnail_frame(observation.image().rgb, state.values, None, None, mask=percept.mask))
        success = bool(steps) and steps[-1].terminated and self.task.is_success(state)
        if not success and failure is None and steps:
            failure = "perception" if steps[-1].perception_failed else "max_steps"
        return EpisodeResult(scenario=scenario, steps=steps, success=success,
                             steps_to_success=len(steps) if success else None, final_rho=_overlap(state),
                             failure=None if success else failure, frames=frames)

    def close(self) -> None:
        """Close the scene and every component."""
        if self._scene is not None:
            self._scene.close()
            self._scene = None
        for component in (self.simulator, self.perception, self.representation, self.policy, self.release_rule,
                          self.task, self.planner, *self.primitives.values()):
            if component is not None:
                component.close()


THUMBNAIL_WIDTH = 320


def thumbnail_frame(rgb: np.ndarray, grid: np.ndarray, grasp_px: np.ndarray | None,
                    release_px: np.ndarray | None, *, mask: np.ndarray | None = None,
                    q_values: np.ndarray | None = None, action_cell: tuple[int, ...] | None = None) -> Frame:
    """A figure frame with the image (and mask) subsampled to at most :data:`THUMBNAIL_WIDTH` px wide."""
    stride = max(1, int(np.ceil(rgb.shape[1] / THUMBNAIL_WIDTH)))
    small_mask = None if mask is None or mask.shape[:2] != rgb.shape[:2] else np.array(mask[::stride, ::stride],
                                                                                        dtype=bool)
    q_map = None if q_values is None else np.array(q_values, dtype=float).reshape(np.shape(grid))
    cell = None if action_cell is None or len(action_cell) != 2 else (int(action_cell[0]), int(action_cell[1]))

    def scaled(p: np.ndarray | None) -> np.ndarray | None:
        return None if p is None else np.asarray(p, dtype=float) / stride

    return Frame(rgb=np.ascontiguousarray(rgb[::stride, ::stride]), grid=np.array(grid),
                 grasp_px=scaled(grasp_px), release_px=scaled(release_px), q_values=q_map, mask=small_mask,
                 action_cell=cell)


def state_goal(state: State) -> Goal:
    """The goal a rope state was built for."""
    goal = getattr(state, "goal", None)
    if not isinstance(goal, Goal):
        raise InputError("the state does not carry its goal")
    return goal


def _table_pose(point: np.ndarray, yaw: float) -> Pose:
    return Pose.from_xyz_yaw(float(point[0]), float(point[1]), float(point[2]), yaw=yaw)


def _overlap(state: State) -> float:
    from .dlo.state import overlap_score

    return float(overlap_score(state.values))
