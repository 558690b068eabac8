"""The training and evaluation protocols, on a Pipeline, for any task.

Training (learning from demonstration, then autonomously, with a curriculum): phase 1, the
demonstrator acts and the learner learns from what it sees; phase 2, the learner acts
(exploring). Goals come from the task's training goals and change every ``change_target_every``
transitions or when the task's progress score reaches the current threshold, which rises from
``threshold_start`` by ``threshold_step`` every ``threshold_every`` transitions up to
``threshold_end``. Evaluation: held-out scenarios (initial configurations and goals from their
own seeded streams), steps until success, success within each milestone, failures by cause.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .episode import EpisodeControl, EpisodeResult, StepRecord, learn_transition, run_episode
from .errors import InputError
from .interfaces import GraspPolicy, Prediction
from .pipeline import Pipeline
from .seeding import spawn_rng, spawn_seed
from .spec import EvaluateSpec, TrainSpec
from .types import Scenario, State, Transition

StepCallback = Callable[[str, str, Scenario, StepRecord], None]
"""Called after every transition with (phase, policy name, scenario, record)."""


def curriculum_threshold(train: TrainSpec, transitions: int) -> float:
    """The progress threshold after ``transitions``: start, raised by step every ``threshold_every``, capped at end."""
    raised = train.threshold_start + train.threshold_step * (transitions // train.threshold_every)
    return float(min(train.threshold_end, raised))


@dataclass
class TrainingResult:
    """What training did: transitions, finished episodes (as JSON summaries) and per-transition metrics."""

    transitions: int
    episodes: list[dict[str, Any]] = field(default_factory=list)
    metrics: list[dict[str, Any]] = field(default_factory=list)
    planned: int = 0
    """Transitions learned from the demonstrator's plans (``train.learn_from_plans``), beside the acted ones."""
    budget: list[dict[str, Any]] = field(default_factory=list)
    """The learner's evaluations during training (``train.evaluate_at``): ``points`` (the budgets it stands
    for), ``transitions`` (the count it was evaluated at: the first episode boundary at or after them),
    ``planned`` (plan transitions learned by then) and ``records`` (one episode summary per held-out scenario)."""


EpisodeCallback = Callable[[dict[str, Any]], None]
"""Called after every finished training episode with its JSON summary."""
CheckpointCallback = Callable[["Trainer"], None]
"""Called at an episode boundary every ``checkpoint_every`` transitions, and when training ends."""
BudgetEvaluator = Callable[["Trainer"], list[dict[str, Any]]]
"""Evaluates the trainer's learner on the held-out scenarios; returns one episode summary per scenario."""


class Trainer:
    """The two-phase training protocol as a resumable loop.

    Episodes are the unit of resumption: :meth:`state` (at an episode boundary) holds the counters,
    the metrics so far, the acting and perception RNG states and the learner's (and demonstrator's)
    ``state_dict``; :meth:`restore` puts them back, after which :meth:`run` continues exactly as an
    uninterrupted run would (each episode resets the scene from its own seed).
    """

    def __init__(self, pipeline: Pipeline, spec: TrainSpec, *, learner: GraspPolicy | None = None,
                 on_step: StepCallback | None = None, on_episode: EpisodeCallback | None = None,
                 on_checkpoint: CheckpointCallback | None = None,
                 evaluate_budget: BudgetEvaluator | None = None) -> None:
        self.pipeline = pipeline
        self.spec = spec
        self.learner = learner if learner is not None else pipeline.policy
        self.demonstrator = pipeline.build_policy(spec.demonstrator)
        self.goals = pipeline.goals("train")[: spec.targets]
        self.rng = spawn_rng(pipeline.seed, "train", "acting")
        self.result = TrainingResult(transitions=0)
        self.episode = 0
        self.on_step, self.on_episode, self.on_checkpoint = on_step, on_episode, on_checkpoint
        self.evaluate_budget = evaluate_budget
        self._checkpointed = 0

    @property
    def total(self) -> int:
        """Transitions the protocol runs: demonstrations plus autonomous ones."""
        return self.spec.demonstrations + self.spec.autonomous

    @property
    def finished(self) -> bool:
        """Whether every transition has been run."""
        return self.result.transitions >= self.total

    def state(self) -> dict[str, Any]:
        """Everything needed to continue from this episode boundary (numpy arrays and plain values)."""
        return {
            "transitions": self.result.transitions, "episode": self.episode, "planned": self.result.planned,
            "metrics": self.result.metrics, "episodes": self.result.episodes, "budget": self.result.budget,
            "rng": {"acting": self.rng.bit_generator.state,
                    "perception": self.pipeline.perception_rng.bit_generator.state},
            "learner": {"name": self.learner.registry_name, "state": self.learner.state_dict()},
            "demonstrator": {"name": self.demonstrator.registry_name, "state": self.demonstrator.state_dict()},
        }

    def restore(self, state: dict[str, Any]) -> None:
        """Continue from what :meth:`state` returned.

        Raises:
            InputError: the state is for another learner or demonstrator.
        """
        for role, policy in (("learner", self.learner), ("demonstrator", self.demonstrator)):
            name = state[role]["name"]
            if name != policy.registry_name:
                raise InputError(f"the checkpoint's {role} is {name!r}, the spec's is {policy.registry_name!r}")
            policy.load_state_dict(state[role]["state"])
        self.result = TrainingResult(transitions=int(state["transitions"]), episodes=list(state["episodes"]),
                                     metrics=list(state["metrics"]), planned=int(state.get("planned", 0)),
                                     budget=list(state.get("budget", [])))
        self.episode = int(state["episode"])
        self.rng.bit_generator.state = state["rng"]["acting"]
        self.pipeline.perception_rng.bit_generator.state = state["rng"]["perception"]
        self._checkpointed = self.result.transitions

    def run(self) -> TrainingResult:
        """Run episodes until every transition is done; checkpoint along the way."""
        while not self.finished:
            self._run_episode()
            self._evaluate_budget()
            due = self.result.transitions - self._checkpointed >= self.spec.checkpoint_every
            if self.on_checkpoint is not None and (due or self.finished):
                self.on_checkpoint(self)
                self._checkpointed = self.result.transitions
        return self.result

    def _evaluate_budget(self) -> None:
        """Evaluate the learner once the next ``evaluate_at`` count is reached.

        Not at the end: the final evaluation is the curve's last point. The training's perception RNG is
        left as it was, so training goes on exactly as without the evaluation.
        """
        if self.evaluate_budget is None or self.finished:
            return
        done = {int(point) for entry in self.result.budget for point in entry["points"]}
        due = [n for n in self.spec.evaluate_at if n <= self.result.transitions and n not in done]
        if not due:
            return
        perception = self.pipeline.perception_rng.bit_generator.state
        records = self.evaluate_budget(self)
        self.pipeline.perception_rng.bit_generator.state = perception
        # One evaluation serves every count this episode passed.
        self.result.budget.append({"points": due, "transitions": self.result.transitions,
                                   "planned": self.result.planned, "records": records})

    def _learn_plans(self, plans: list[tuple[State, int, Prediction]], *, taken: tuple[State, int],
                     threshold: float) -> None:
        """Store the demonstrator's simulated alternatives (all but the acted step) in the learner, no updates."""
        task = self.pipeline.task
        for state, action, prediction in plans:
            if (state is taken[0] and action == taken[1]) or prediction.failed:
                continue
            self.learner.learn(Transition(
                state=state, action=action, reward=prediction.reward, next_state=prediction.next_state,
                terminated=task.progress(prediction.next_state) >= threshold, truncated=False,
                info={"phase": "plan"}), updates=0)
            self.result.planned += 1

    def _actor(self, transitions: int) -> GraspPolicy:
        return self.demonstrator if transitions < self.spec.demonstrations else self.learner

    def _run_episode(self) -> None:
        pipeline, result = self.pipeline, self.result
        goal = self.goals[self.episode % len(self.goals)]
        scenario = Scenario(name=f"train-{self.episode:04d}", goal=goal,
                            seed=spawn_seed(pipeline.seed, "train", self.episode))
        control = TrainingControl(self)

        def on_step(record: StepRecord) -> None:
            if self.on_step is not None:
                self.on_step("train", record.policy, scenario, record)

        episode = run_episode(pipeline.stepper, scenario, control, rng=self.rng, on_step=on_step)
        steps = episode.steps
        final = control.last_progress
        summary = EpisodeResult(
            scenario=scenario, steps=steps,
            success=bool(steps) and final >= curriculum_threshold(self.spec, max(0, result.transitions - 1)),
            steps_to_success=None, final_progress=final if steps else 0.0, failure=None,
            progress_name=pipeline.task.progress_metric).to_json()
        result.episodes.append(summary)
        if self.on_episode is not None:
            self.on_episode(summary)
        self.episode += 1


class TrainingControl(EpisodeControl):
    """A training episode: the demonstrator or the learner acts by the transition count; the curriculum stops it.

    The episode ends when the task's progress reaches the curriculum threshold or the task says the
    episode is over (:meth:`~manipipe.core.interfaces.task.Task.is_terminal`; both terminal transitions
    for the learner), after ``change_target_every`` steps, on a simulator fault or when the budget is spent.
    """

    def __init__(self, trainer: Trainer) -> None:
        spec = trainer.spec
        super().__init__(trainer.learner, explore=True,
                         limit=min(spec.change_target_every, trainer.total - trainer.result.transitions))
        self.trainer = trainer
        self.start = trainer.result.transitions
        self.threshold = curriculum_threshold(spec, self.start)
        self.reached = False
        self.last = False
        self.last_progress = 0.0

    def actor(self, step: int) -> GraspPolicy:
        """The demonstrator during the first ``demonstrations`` transitions, then the learner."""
        return self.trainer._actor(self.start + step)

    def explore(self, actor: GraspPolicy) -> bool:
        """The learner explores; the demonstrator does not."""
        return actor is self.trainer.learner

    def done(self, record: StepRecord, *, step: int, next_state: State) -> bool:
        """Done at the curriculum threshold, the episode's or the budget's last step, or a fault."""
        trainer = self.trainer
        self.threshold = curriculum_threshold(trainer.spec, trainer.result.transitions)
        self.last_progress = trainer.pipeline.task.progress(next_state)
        self.reached = self.last_progress >= self.threshold or record.terminated
        self.last = self.reached or step + 1 >= self.limit or record.fault is not None
        return self.last

    def learn(self, *, step: int, state: State, action: int, record: StepRecord, next_state: State,
              next_action: int | None, planned: list[Any]) -> None:
        """Learn from the step (and the demonstrator's plans); keep the training metrics row."""
        trainer = self.trainer
        spec, result = trainer.spec, trainer.result
        demonstrating = result.transitions < spec.demonstrations
        phase = "demonstration" if demonstrating else "autonomous"
        if spec.learn_from_plans and demonstrating:
            trainer._learn_plans(planned, taken=(state, action), threshold=self.threshold)
        learn_transition(trainer.learner, state=state, action=action, record=record, next_state=next_state,
                         next_action=next_action, terminated=self.reached, truncated=self.last and not self.reached,
                         info={"phase": phase}, updates=spec.updates_per_transition)
        progress_name = trainer.pipeline.task.progress_metric
        result.metrics.append({"transition": result.transitions, "threshold": self.threshold, "phase": phase,
                               "reward": record.reward, progress_name: self.last_progress,
                               "void_grasp": record.void_grasp, **record.learn_metrics})
        result.transitions += 1


def train(pipeline: Pipeline, spec: TrainSpec, *, on_step: StepCallback | None = None) -> TrainingResult:
    """Run the two-phase training protocol; the pipeline's policy learns from every transition."""
    return Trainer(pipeline, spec, on_step=on_step).run()


def evaluation_scenarios(pipeline: Pipeline, spec: EvaluateSpec) -> list[Scenario]:
    """``spec.scenarios`` held-out scenarios: seeded initial shapes and target placements of their own."""
    goals = pipeline.goals(f"evaluate-{spec.seed}")
    return [Scenario(name=f"eval-{i:03d}", goal=goals[i % len(goals)], seed=spawn_seed(spec.seed, "scenario", i))
            for i in range(spec.scenarios)]


@dataclass
class PolicyEvaluation:
    """Results of one policy on the evaluation scenarios.

    ``records`` holds every scenario's episode summary (:meth:`EpisodeResult.to_json`) in scenario
    order, and every statistic is computed from them, so an evaluation resumed from a checkpoint
    (whose earlier episodes exist only as records) reports the same numbers. ``episodes`` holds the
    episodes run in this process, with their steps and frames.
    """

    policy: str
    records: list[dict[str, Any]]
    milestones: Sequence[int]
    episodes: list[EpisodeResult] = field(default_factory=list)
    progress_name: str = "progress"
    """The task's progress metric (records hold ``final_<progress_name>``)."""

    def success_within(self, steps: int) -> float:
        """Fraction of scenarios solved in at most ``steps`` steps."""
        solved = [r for r in self.records if r["success"] and r["steps_to_success"] is not None
                  and r["steps_to_success"] <= steps]
        return len(solved) / max(1, len(self.records))

    def failures(self) -> dict[str, int]:
        """Unsolved scenarios by cause."""
        counts: dict[str, int] = {}
        for record in self.records:
            if not record["success"]:
                cause = record["failure"] or "max_steps"
                counts[cause] = counts.get(cause, 0) + 1
        return counts

    def summary(self) -> dict[str, Any]:
        """A JSON-able summary."""
        solved = [r["steps_to_success"] for r in self.records if r["steps_to_success"] is not None]
        return {
            "policy": self.policy,
            "scenarios": len(self.records),
            "solved": len(solved),
            "success_within": {str(m): self.success_within(m) for m in self.milestones},
            "mean_steps_to_success": float(np.mean(solved)) if solved else None,
            "median_steps_to_success": float(np.median(solved)) if solved else None,
            f"mean_final_{self.progress_name}": float(np.mean([r[f"final_{self.progress_name}"]
                                                                for r in self.records])) if self.records else None,
            "failures": self.failures(),
            "void_grasps": int(sum(r["void_grasps"] for r in self.records)),
            "perception_failures": int(sum(r["perception_failures"] for r in self.records)),
            "simulator_faults": int(sum(r["faults"] for r in self.records)),
        }


EvaluationCallback = Callable[[str, int, EpisodeResult], None]
"""Called after every evaluated episode with (policy name, scenario index, episode)."""


def evaluate(
    pipeline: Pipeline,
    spec: EvaluateSpec,
    *,
    policies: dict[str, GraspPolicy],
    scenarios: Sequence[Scenario] | None = None,
    frames_for: str | None = None,
    on_step: StepCallback | None = None,
    on_episode: EvaluationCallback | None = None,
    done: Mapping[str, Sequence[dict[str, Any]]] | None = None,
) -> dict[str, PolicyEvaluation]:
    """Evaluate every policy greedily on the same held-out scenarios.

    ``done`` maps a policy to the records of its first scenarios already evaluated (a resumed run):
    those scenarios are not run again. Each scenario's acting RNG comes from its own seed.
    """
    scenarios = list(scenarios) if scenarios is not None else evaluation_scenarios(pipeline, spec)
    results: dict[str, PolicyEvaluation] = {}
    for name, policy in policies.items():
        episodes: list[EpisodeResult] = []
        records = [dict(r) for r in (done or {}).get(name, [])][: len(scenarios)]
        for index, scenario in enumerate(scenarios):
            if index < len(records):
                continue
            rng = spawn_rng(spec.seed, "acting", name, index)

            def report(record: StepRecord, scenario: Scenario = scenario, name: str = name) -> None:
                if on_step is not None:
                    on_step("evaluate", name, scenario, record)

            episode = pipeline.run_episode(scenario, policy=policy, rng=rng, explore=False,
                                           max_steps=spec.max_steps, keep_frames=name == frames_for
                                           and index < spec.figures, on_step=report)
            if not episode.success:
                episode.failure = pipeline.task.diagnose_failure(episode.failure, scene=pipeline.scene,
                                                                 goal=scenario.goal)
            episodes.append(episode)
            records.append(episode.to_json())
            if on_episode is not None:
                on_episode(name, index, episode)
        results[name] = PolicyEvaluation(policy=name, records=records, milestones=spec.milestones, episodes=episodes,
                                         progress_name=pipeline.task.progress_metric)
    return results
