"""Tasks: goals, how an action becomes motion, reward, metrics, success and termination."""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ..errors import InvalidInputError
from ..types import (
    Execution,
    Goal,
    GoalContext,
    GraspTarget,
    PrimitiveResult,
    PublishedResult,
    ReleaseTarget,
    Scenario,
    State,
)
from .component import Component

if TYPE_CHECKING:
    from ..config import ComponentConfig
    from ..episode import EpisodeResult
    from ..scenes.description import SceneDescription
    from .planner import Planner
    from .primitive import MotionPrimitive
    from .simulator import Scene


class Task(Component):
    """What an application asks of the pipeline; the generic loop calls only these methods.

    - :meth:`scene_description`: the scene, in backend-neutral elements every simulator compiles.
    - :meth:`goals`: the goal set (target shapes, objects to place), made reachable in the scene.
    - :meth:`execute`: how one decision (an action with its grasp and release targets) becomes a
      sequence of motion primitives on the scene's robot, and what the scene does afterwards
      (e.g. come to rest: a belt never does, so that is the task's choice).
    - :meth:`reward` from the states *and* the primitives' results; :meth:`metrics`, the
      per-step numbers the task declares (its :attr:`progress_metric` among them).
    - :meth:`is_success`, :meth:`is_terminal` (the episode is over, solved or not: success by
      default), :meth:`is_truncated`, :meth:`progress` (a score in [0, 1] the training curriculum
      compares with its threshold).
    - :meth:`start_episode`: what happens after a reset before the first decision (waiting for a
      sensor's signal); nothing by default.

    Reports ask the task for what only it knows: :meth:`evaluation_extras` (numbers for the
    summary), :meth:`published_results` (a paper's table to set results beside),
    :meth:`report_notes`, :meth:`success_ceiling` and :meth:`episode_figures`.

    Class attributes:
        required_primitives: the primitive actions :meth:`execute` uses, by name; a pipeline builds
            these when the spec lists none and refuses a spec that lacks one.
        progress_metric: the name reports give :meth:`progress` (``final_<name>`` per episode).
        progress_label: how figures label it (the name when empty).
        success_description: how reports say what success is.
        needs: what the task's representation reads from each percept, in the names
            :attr:`Perception.provides <manipipe.core.interfaces.perception.Perception.provides>` uses
            (``mask``, ``path``, ``features:GROUP``); a spec whose perception provides less is refused
            when it is validated. Empty: not declared (not checked).
        needs_planner: whether :meth:`execute` moves an arm through the spec's planner whatever
            its params; ``needs_planner_when``: ``(dotted param, value)`` pairs with which it does
            (see :meth:`planner_reason`).
    """

    role: ClassVar[str] = "task"
    required_primitives: ClassVar[tuple[str, ...]] = ()
    progress_metric: ClassVar[str] = "progress"
    progress_label: ClassVar[str] = ""
    success_description: ClassVar[str] = "the task's success condition holds"
    needs: ClassVar[frozenset[str]] = frozenset()
    needs_planner: ClassVar[bool] = False
    needs_planner_when: ClassVar[tuple[tuple[str, object], ...]] = ()

    @classmethod
    def planner_reason(cls, config: ComponentConfig) -> str | None:
        """Why this task, with params ``config``, needs a ``planner`` section; None when it runs without one.

        Validation refuses a spec without a planner when this gives a reason: always with
        :attr:`needs_planner`, else when a dotted param of :attr:`needs_planner_when` has its value.
        """
        if cls.needs_planner:
            return "it moves an arm through the planner"
        for dotted, value in cls.needs_planner_when:
            current: object = config
            for part in dotted.split("."):
                current = getattr(current, part, None)
            if current == value:
                return f"its params.{dotted} is {value}"
        return None

    def scene_description(self, *, seed: int) -> SceneDescription:
        """The scene this task runs in; what is random in it (textures, clutter) is drawn from ``seed``.

        Raises:
            InputError: the task describes no scene (it cannot run in a simulator).
        """
        from ..errors import InputError

        raise InputError(f"the task {self.registry_name!r} describes no scene, so no simulator can run it")

    def goals(self, *, context: GoalContext, rng: np.random.Generator) -> list[Goal]:
        """The task's goal set, made reachable for ``context``."""
        goals = self._goals(context=context, rng=rng)
        if not goals:
            raise InvalidInputError(f"{self.registry_name}: the task produced no goals")
        return goals

    def execute(self, *, state: State, grasp: GraspTarget, release: ReleaseTarget, scene: Scene,
                primitives: Mapping[str, MotionPrimitive], planner: Planner | None) -> Execution:
        """Carry out one decision on ``scene``: the primitives it takes, in order, and their results.

        Physical failures (nothing grasped, no path, a simulator fault) are results, never raised.
        """
        missing = [name for name in self.required_primitives if name not in primitives]
        if missing:
            raise InvalidInputError(f"{self.registry_name}: needs the primitive(s) {', '.join(missing)}")
        return self._execute(state=state, grasp=grasp, release=release, scene=scene, primitives=primitives,
                             planner=planner)

    def reward(self, *, state: State, action: int, next_state: State,
               results: Mapping[str, PrimitiveResult] | None = None) -> float:
        """The reward for ``action`` in ``state`` that led to ``next_state`` through the primitives' ``results``."""
        value = float(self._reward(state=state, action=action, next_state=next_state, results=results or {}))
        if not np.isfinite(value):
            raise InvalidInputError(f"{self.registry_name}: reward is not finite ({value})")
        return value

    def metrics(self, *, state: State, next_state: State,
                results: Mapping[str, PrimitiveResult] | None = None) -> dict[str, float]:
        """The task's per-step metrics (names it declares; JSON numbers); none by default."""
        del state, next_state, results
        return {}

    @abc.abstractmethod
    def is_success(self, state: State) -> bool:
        """Whether ``state`` meets the goal."""

    def is_terminal(self, state: State) -> bool:
        """Whether the episode ends in ``state`` (no decision follows it); its success by default.

        A task whose episodes can end unsolved (an object that got away) says so here; learners
        do not bootstrap from a terminal state.
        """
        return self.is_success(state)

    def start_episode(self, *, scene: Scene, scenario: Scenario) -> Execution | None:
        """Run the scene from a reset to the first decision (e.g. wait for a sensor's signal); None: nothing to do.

        The returned execution's ``controller`` is carried by the first observation.
        """
        del scene, scenario
        return None

    def progress(self, state: State) -> float:
        """How far ``state`` is towards the goal, in [0, 1] (1 at success, 0 otherwise, unless overridden)."""
        return 1.0 if self.is_success(state) else 0.0

    def is_truncated(self, *, step: int) -> bool:
        """Whether the step budget is spent after ``step`` steps."""
        return False

    def diagnose_failure(self, failure: str | None, *, scene: Scene, goal: Goal) -> str | None:
        """A finer cause for an unsolved episode, looking at the scene as it ended (the cause itself by default)."""
        del scene, goal
        return failure

    def evaluation_extras(self, *, scenarios: Sequence[Scenario], reset: Callable[[Scenario], State],
                          seed: int) -> dict[str, Any]:
        """Task-specific numbers for a run's summary, computed on the evaluation scenarios (none by default).

        Args:
            scenarios: the held-out scenarios.
            reset: ``reset(scenario) -> State`` puts the scene into a scenario and returns its state.
            seed: the run's master seed.
        """
        del scenarios, reset, seed
        return {}

    def published_results(self) -> list[PublishedResult]:
        """Published results to set this task's evaluations beside (none by default)."""
        return []

    def report_notes(self, summary: Mapping[str, Any]) -> list[str]:
        """Markdown lines for the report's evaluation section, from the run's summary (none by default)."""
        del summary
        return []

    def success_ceiling(self, summary: Mapping[str, Any]) -> tuple[float, str] | None:
        """The best success rate any policy can reach here and its label, when the task knows one."""
        del summary
        return None

    def episode_figures(self, episode: EpisodeResult, *, directory: Path, policy: str) -> list[Path]:
        """Figures of one evaluated episode with frames (none by default); returns the files written."""
        del episode, directory, policy
        return []

    @abc.abstractmethod
    def _goals(self, *, context: GoalContext, rng: np.random.Generator) -> list[Goal]:
        """Build the goal set."""

    @abc.abstractmethod
    def _execute(self, *, state: State, grasp: GraspTarget, release: ReleaseTarget, scene: Scene,
                 primitives: Mapping[str, MotionPrimitive], planner: Planner | None) -> Execution:
        """Run the primitives for validated inputs."""

    @abc.abstractmethod
    def _reward(self, *, state: State, action: int, next_state: State,
                results: Mapping[str, PrimitiveResult]) -> float:
        """Compute the reward."""
