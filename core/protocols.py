"""The training and evaluation protocols, on a Pipeline, for any task.

Training (learning from demonstration, then autonomously, with a curriculum): phase 1, the
demonstrator acts and the learner learns from what it sees; phase 2, the learner acts
(exploring). Goals come from the task's training goals and change every ``change_target_every``
transitions or when the task's progress score reaches the current threshold, which rises from
``threshold_start`` by ``threshold_step`` every ``threshold_every`` transitions up to
``threshold_end``. Reaching the threshold changes the goal without ending the return (the
transition is truncated, not terminal: ``train.terminal_at_threshold``) and the scene goes on as
it lies under the new goal (``train.keep_scene``). The demonstration phase can be
recorded once and replayed into any learner (:mod:`.demonstrations`). Evaluation: scenarios of
a protocol (``held_out``: initial configurations and goals from their own seeded streams;
``paper``: the training goals from new initial configurations), steps until success, success
within each milestone, failures by cause.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from .demonstrations import DemonstrationLog, Ending, learner_view, transition_from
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
ReplayedStepCallback = Callable[[dict[str, Any]], None]
"""Called for every transition replayed from recorded demonstrations with its metrics-log row."""


@dataclass
class StopRequest:
    """A request to stop training at the next episode boundary where a checkpoint can be written.

    Set from a signal handler (:func:`manipipe.core.runner.stop_on_signals`): the trainer checkpoints
    there and raises :class:`TrainingStopped`, so that ``--resume`` continues from that transition.
    """

    requested: bool = False
    graceful: bool = False
    """Whether a signal now asks for a stop at the next boundary (training) rather than at once."""


class TrainingStopped(KeyboardInterrupt):
    """Training stopped on request, after writing a checkpoint at ``transitions``."""

    def __init__(self, transitions: int) -> None:
        super().__init__(f"stopped after {transitions} transitions")
        self.transitions = transitions


class Trainer:
    """The two-phase training protocol as a resumable loop.

    Episodes are the unit of resumption: :meth:`state` (at an episode boundary) holds the counters,
    the metrics so far, the acting and perception RNG states and the learner's (and demonstrator's)
    ``state_dict``; :meth:`restore` puts them back, after which :meth:`run` continues exactly as an
    uninterrupted run would. An episode resets the scene from its own seed, or, with
    ``train.keep_scene``, goes on from the scene the last one left: the state then also holds the
    scene itself (:meth:`~manipipe.core.interfaces.simulator.Scene.export_state`), which
    :meth:`restore` imports into the scene built anew. A scene that cannot export its state is
    checkpointed only where it resets.
    """

    def __init__(self, pipeline: Pipeline, spec: TrainSpec, *, learner: GraspPolicy | None = None,
                 on_step: StepCallback | None = None, on_episode: EpisodeCallback | None = None,
                 on_checkpoint: CheckpointCallback | None = None,
                 evaluate_budget: BudgetEvaluator | None = None,
                 demonstrations: DemonstrationLog | None = None, record: DemonstrationLog | None = None,
                 on_replayed_step: ReplayedStepCallback | None = None,
                 on_recorded: Callable[[DemonstrationLog], None] | None = None,
                 stop: StopRequest | None = None) -> None:
        self.pipeline = pipeline
        self.stop = stop if stop is not None else StopRequest()
        """Set it to stop at the next checkpointable episode boundary (a checkpoint is written there)."""
        self.spec = spec
        self.learner = learner if learner is not None else pipeline.policy
        self.demonstrator = pipeline.build_policy(spec.demonstrator)
        self.goals = pipeline.goals("train")[: spec.targets]
        self.rng = spawn_rng(pipeline.seed, "train", "acting")
        self.result = TrainingResult(transitions=0)
        self.episode = 0
        self.on_step, self.on_episode, self.on_checkpoint = on_step, on_episode, on_checkpoint
        self.evaluate_budget = evaluate_budget
        self.demonstrations = demonstrations
        """A recorded demonstration phase to replay instead of running it (see :mod:`..demonstrations`)."""
        self.record = record
        """An empty log to record the demonstration phase into (a resumed run gets the part recorded before its
        checkpoint back from :meth:`restore`)."""
        self.on_replayed_step = on_replayed_step
        self.on_recorded = on_recorded
        """Called with :attr:`record` once it holds the whole demonstration phase."""
        self._checkpointed = 0
        self._keep_scene = False
        """Whether the next episode goes on from the scene as the last one left it (``spec.keep_scene``)."""
        self._scene_since = 0
        """Transitions since the scene was last reset."""
        self._scene_episode = 0
        """The episode that last reset the scene (a resumed run rebuilds the kept scene with its scenario)."""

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
            # A recording in progress: its log is saved only when the demonstration phase ends.
            "recording": self.record.episodes if self.record is not None and not self.record.end else None,
            # The scene the next episode goes on from (train.keep_scene); None where it resets.
            "scene": {"episode": self._scene_episode, "since": self._scene_since,
                      "state": self.pipeline.scene.export_state(),
                      "perception": self.pipeline.stepper.perception.memory_state()} if self._keep_scene else None,
        }

    def restore(self, state: dict[str, Any]) -> None:
        """Continue from what :meth:`state` returned.

        Raises:
            InputError: the state is for another learner or demonstrator, it stops inside the demonstration
                phase without the recording of it that :attr:`record` is to complete, or its kept scene is not
                this pipeline's.
        """
        for role, policy in (("learner", self.learner), ("demonstrator", self.demonstrator)):
            name = state[role]["name"]
            if name != policy.registry_name:
                raise InputError(f"the checkpoint's {role} is {name!r}, the spec's is {policy.registry_name!r}")
            policy.load_state_dict(state[role]["state"])
        done = int(state["transitions"])
        if self.record is not None and 0 < done < self.spec.demonstrations:
            if state.get("recording") is None:
                raise InputError(f"the checkpoint stops at transition {done} of the demonstrations without "
                                 f"recording them, so their log cannot be completed: resume without "
                                 f"--demonstrations, or start a new run with it")
            self.record.episodes = list(state["recording"])
        self.result = TrainingResult(transitions=done, episodes=list(state["episodes"]),
                                     metrics=list(state["metrics"]), planned=int(state.get("planned", 0)),
                                     budget=list(state.get("budget", [])))
        self.episode = int(state["episode"])
        kept = state.get("scene")
        self._keep_scene, self._scene_since = kept is not None, 0
        if kept is not None:  # build the scene as its episode reset it, then put the saved world in it
            self._scene_episode, self._scene_since = int(kept["episode"]), int(kept["since"])
            self.pipeline.stepper.reset(self._scenario(self._scene_episode))
            self.pipeline.scene.import_state(kept["state"])
            self.pipeline.stepper.perception.load_memory_state(kept.get("perception"))
        self.rng.bit_generator.state = state["rng"]["acting"]
        self.pipeline.perception_rng.bit_generator.state = state["rng"]["perception"]
        self._checkpointed = self.result.transitions

    def run(self) -> TrainingResult:
        """Run episodes until every transition is done; checkpoint along the way (at episode boundaries)."""
        if self.record is not None and self.record.transitions != self.result.transitions:
            self.record = None  # resumed past the demonstration phase: nothing is left to record
        while not self.finished:
            if self._replaying:
                self._replay_episode()
            else:
                self._run_episode()
            self._evaluate_budget()
            due = self.result.transitions - self._checkpointed >= self.spec.checkpoint_every
            exportable = not self._keep_scene or self.pipeline.scene.supports_state_export
            stopping = self.stop.requested and not self.finished and exportable
            if self.on_checkpoint is not None and (due or self.finished or stopping) and exportable:
                self.on_checkpoint(self)
                self._checkpointed = self.result.transitions
            if stopping:
                raise TrainingStopped(self.result.transitions)
        return self.result

    @property
    def _replaying(self) -> bool:
        """Whether the next episode comes from the recorded demonstrations."""
        return self.demonstrations is not None and self.result.transitions < self.spec.demonstrations

    def _replay_episode(self) -> None:
        """Give the learner the next recorded demonstration episode, call for call (no scene is touched)."""
        log, result, spec = self.demonstrations, self.result, self.spec
        assert log is not None
        if self.episode >= len(log.episodes):
            raise InputError(f"the recorded demonstrations end at episode {len(log.episodes)} before transition "
                             f"{spec.demonstrations}: record them again")
        entry = log.episodes[self.episode]
        for step in entry["steps"]:
            if spec.learn_from_plans:
                for planned in step["planned"]:
                    self.learner.learn(transition_from(planned, terminal_at_threshold=spec.terminal_at_threshold),
                                       updates=0)
                    result.planned += 1
            metrics: dict[str, float] = {}
            if step["acted"] is not None:
                acted = transition_from(step["acted"], terminal_at_threshold=spec.terminal_at_threshold)
                metrics = self.learner.learn(acted, updates=spec.updates_per_transition)
            result.metrics.append({**step["metrics"], **metrics})
            if self.on_replayed_step is not None and step["row"] is not None:
                self.on_replayed_step({**step["row"], **{f"learn_{k}": v for k, v in metrics.items()}})
            result.transitions += 1
        summary = dict(entry["summary"])
        result.episodes.append(summary)
        if self.on_episode is not None:
            self.on_episode(summary)
        self.episode += 1
        if result.transitions >= spec.demonstrations:  # continue as the recording run went on
            end = log.end
            self.rng.bit_generator.state = end["rng"]["acting"]
            self.pipeline.perception_rng.bit_generator.state = end["rng"]["perception"]
            self.demonstrator.load_state_dict(end["demonstrator"])
            self._keep_scene = False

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
        memory = copy.deepcopy(self.pipeline.stepper.perception.memory_state())
        snapshot = self.pipeline.scene.save_state() if self._keep_scene else None
        records = self.evaluate_budget(self)
        if snapshot is not None:  # the evaluation reset the scene: put the kept one back
            self.pipeline.scene.restore_state(snapshot)
            self.pipeline.scene.discard_state(snapshot)
        self.pipeline.perception_rng.bit_generator.state = perception
        self.pipeline.stepper.perception.load_memory_state(memory)
        # One evaluation serves every count this episode passed.
        self.result.budget.append({"points": due, "transitions": self.result.transitions,
                                   "planned": self.result.planned, "records": records})

    def _plan_transitions(self, plans: list[tuple[State, int, Prediction]], *, taken: tuple[State, int],
                          threshold: float) -> list[tuple[Transition, Ending]]:
        """The demonstrator's simulated alternatives (all but the acted step) as transitions, with their endings."""
        task = self.pipeline.task
        transitions = []
        for state, action, prediction in plans:
            if (state is taken[0] and action == taken[1]) or prediction.failed:
                continue
            ending = Ending(task_terminal=task.is_terminal(prediction.next_state),
                            at_threshold=task.progress(prediction.next_state) >= threshold, last=False)
            terminated, truncated = ending.flags(terminal_at_threshold=self.spec.terminal_at_threshold)
            transitions.append((Transition(
                state=state, action=action, reward=prediction.reward, next_state=prediction.next_state,
                terminated=terminated, truncated=truncated, info={"phase": "plan"}), ending))
        return transitions

    def _learn_plans(self, transitions: list[tuple[Transition, Ending]]) -> None:
        """Store the demonstrator's simulated alternatives in the learner, without gradient updates."""
        for transition, _ in transitions:
            self.learner.learn(transition, updates=0)
            self.result.planned += 1

    def _actor(self, transitions: int) -> GraspPolicy:
        return self.demonstrator if transitions < self.spec.demonstrations else self.learner

    def _scenario(self, episode: int) -> Scenario:
        """Training episode ``episode``'s scenario: the goals in turn, a seed of its own."""
        return Scenario(name=f"train-{episode:04d}", goal=self.goals[episode % len(self.goals)],
                        seed=spawn_seed(self.pipeline.seed, "train", episode))

    def _run_episode(self) -> None:
        pipeline, result, spec = self.pipeline, self.result, self.spec
        scenario = self._scenario(self.episode)
        control = TrainingControl(self)
        recording = self.record is not None and result.transitions < spec.demonstrations
        if recording:
            assert self.record is not None
            self.record.start_episode()

        def on_step(record: StepRecord) -> None:
            if recording:
                assert self.record is not None
                self.record.set_row({"scenario": scenario.name, "goal": scenario.goal.name, **record.to_json()})
            if self.on_step is not None:
                self.on_step("train", record.policy, scenario, record)

        kept = self._keep_scene
        if not kept:
            self._scene_since, self._scene_episode = 0, self.episode
        episode = run_episode(pipeline.stepper, scenario, control, rng=self.rng, on_step=on_step, keep_scene=kept)
        steps = episode.steps
        self._scene_since += len(steps)
        last = steps[-1] if steps else None
        self._keep_scene = bool(
            spec.keep_scene and last is not None and last.fault is None and not last.terminated
            and self._scene_since < spec.keep_scene_for and not self.finished
            and result.transitions != spec.demonstrations)
        final = control.last_progress
        summary = EpisodeResult(
            scenario=scenario, steps=steps,
            success=bool(steps) and final >= curriculum_threshold(self.spec, max(0, result.transitions - 1)),
            steps_to_success=None, final_progress=final if steps else 0.0, failure=None,
            progress_name=pipeline.task.progress_metric).to_json()
        result.episodes.append(summary)
        if recording:
            assert self.record is not None
            self.record.end_episode(summary)
            if result.transitions >= spec.demonstrations:
                self.record.end = {"rng": {"acting": self.rng.bit_generator.state,
                                           "perception": pipeline.perception_rng.bit_generator.state},
                                   "demonstrator": self.demonstrator.state_dict()}
                if self.on_recorded is not None:
                    self.on_recorded(self.record)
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
        done = trainer.result.transitions
        limit = min(spec.change_target_every, trainer.total - done)
        if done < spec.demonstrations:  # an episode is demonstrated or autonomous, never both
            limit = min(limit, spec.demonstrations - done)
        super().__init__(trainer.learner, explore=True, limit=limit)
        self.trainer = trainer
        self.start = trainer.result.transitions
        self.threshold = curriculum_threshold(spec, self.start)
        self.reached = False
        """Whether the step reached the curriculum threshold or the task ended the episode."""
        self.terminal = False
        """Whether the step is a terminal transition for the learner (the task's end, or the threshold when
        ``train.terminal_at_threshold``)."""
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
        at_threshold = self.last_progress >= self.threshold
        self.reached = at_threshold or record.terminated
        self.terminal = record.terminated or (at_threshold and trainer.spec.terminal_at_threshold)
        self.last = self.reached or step + 1 >= self.limit or record.fault is not None
        # The logged flag is the training episode's end, as the learner is told (the task's own step budget
        # is evaluation's: a training episode runs by change_target_every).
        record.truncated = self.last and not self.terminal
        return self.last

    def needs_next_action(self) -> bool:
        """An on-policy learner (SARSA) also needs the action in the state where the episode is cut."""
        return self.trainer.learner.needs_next_action

    def learn(self, *, step: int, state: State, action: int, record: StepRecord, next_state: State,
              next_action: int | None, planned: list[Any]) -> None:
        """Learn from the step (and the demonstrator's plans); keep the training metrics row."""
        trainer = self.trainer
        spec, result = trainer.spec, trainer.result
        demonstrating = result.transitions < spec.demonstrations
        phase = "demonstration" if demonstrating else "autonomous"
        recording = trainer.record is not None and demonstrating
        plans = trainer._plan_transitions(planned, taken=(state, action), threshold=self.threshold) \
            if demonstrating and (spec.learn_from_plans or recording) else []
        if spec.learn_from_plans:
            trainer._learn_plans(plans)
        acted = Transition(state=state, action=action, reward=record.reward, next_state=next_state,
                           terminated=self.terminal, truncated=self.last and not self.terminal,
                           next_action=next_action, info={"phase": phase})
        learn_transition(trainer.learner, state=state, action=action, record=record, next_state=next_state,
                         next_action=next_action, terminated=acted.terminated, truncated=acted.truncated,
                         info=acted.info, updates=spec.updates_per_transition)
        progress_name = trainer.pipeline.task.progress_metric
        row = {"transition": result.transitions, "threshold": self.threshold, "phase": phase,
               "reward": record.reward, progress_name: self.last_progress, "void_grasp": record.void_grasp}
        if recording:
            assert trainer.record is not None
            ending = Ending(task_terminal=record.terminated, at_threshold=self.last_progress >= self.threshold,
                            last=self.last)
            trainer.record.add_step(planned=[(_learner_transition(t), e) for t, e in plans],
                                    acted=None if record.fault is not None else (_learner_transition(acted), ending),
                                    metrics=row)
        result.metrics.append({**row, **record.learn_metrics})
        result.transitions += 1


def _learner_transition(transition: Transition) -> Transition:
    """``transition`` with both states reduced to what a learner may see."""
    return Transition(state=learner_view(transition.state), action=transition.action, reward=transition.reward,
                      next_state=learner_view(transition.next_state), terminated=transition.terminated,
                      truncated=transition.truncated, next_action=transition.next_action, info=dict(transition.info))


def train(pipeline: Pipeline, spec: TrainSpec, *, on_step: StepCallback | None = None) -> TrainingResult:
    """Run the two-phase training protocol; the pipeline's policy learns from every transition."""
    return Trainer(pipeline, spec, on_step=on_step).run()


def evaluation_scenarios(pipeline: Pipeline, spec: EvaluateSpec, protocol: str = "held_out") -> list[Scenario]:
    """``spec.scenarios`` evaluation scenarios of ``protocol`` (see ``EvaluateSpec.protocol``).

    ``held_out``: seeded initial configurations and goals placed from a stream of their own (never
    trained on). ``paper``: the training goals (the first ``train.targets``, as training placed
    them) from new seeded initial configurations.
    """
    if protocol == "paper":
        train = pipeline.resolved.spec.train
        goals = pipeline.goals("train")[: train.targets if train is not None else spec.scenarios]
        return [Scenario(name=f"paper-{i:03d}", goal=goals[i % len(goals)],
                         seed=spawn_seed(spec.seed, "paper-scenario", i)) for i in range(spec.scenarios)]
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


@dataclass(frozen=True)
class EvaluationEpisode:
    """One greedy evaluation episode as plain data: the policy (by name), the scenario, how to run it.

    Everything the episode draws comes from here: the acting stream from ``(seed, policy, index)``,
    the scene reset, the planner's and perception's streams from the scenario's seed. So an
    episode's record is the same whichever episodes ran before it, in whichever process.
    """

    policy: str
    index: int
    scenario: Scenario
    seed: int
    """The evaluation's seed (``evaluate.seed``): the acting stream is ``spawn_rng(seed, "acting", policy, index)``."""
    max_steps: int
    keep_frames: bool = False


class EpisodeRunner(Protocol):
    """Runs evaluation episodes elsewhere (worker processes) and yields each as it finishes, in any order."""

    def run(self, pipeline: Pipeline, policies: Mapping[str, GraspPolicy],
            episodes: Sequence[EvaluationEpisode]) -> Iterator[tuple[EvaluationEpisode, EpisodeResult]]:
        """Run every one of ``episodes`` with ``policies[episode.policy]``; yield (episode, result) pairs."""


def run_evaluation_episode(pipeline: Pipeline, policy: GraspPolicy, episode: EvaluationEpisode, *,
                           on_step: Callable[[StepRecord], None] | None = None) -> EpisodeResult:
    """Run ``episode`` greedily with ``policy`` on ``pipeline``; an unsolved one's failure is diagnosed by the task."""
    rng = spawn_rng(episode.seed, "acting", episode.policy, episode.index)
    result = pipeline.run_episode(episode.scenario, policy=policy, rng=rng, explore=False,
                                  max_steps=episode.max_steps, keep_frames=episode.keep_frames, on_step=on_step)
    if not result.success:
        result.failure = pipeline.task.diagnose_failure(result.failure, scene=pipeline.scene,
                                                        goal=episode.scenario.goal)
    return result


def evaluate(
    pipeline: Pipeline,
    spec: EvaluateSpec,
    *,
    policies: dict[str, GraspPolicy],
    scenarios: Sequence[Scenario] | None = None,
    frames_for: str | None = None,
    on_step: StepCallback | None = None,
    on_episode: EvaluationCallback | None = None,
    done: Mapping[str, Sequence[dict[str, Any] | None]] | None = None,
    runner: EpisodeRunner | None = None,
) -> dict[str, PolicyEvaluation]:
    """Evaluate every policy greedily on the same held-out scenarios.

    ``done`` maps a policy to the records of scenarios already evaluated (a resumed run), by
    scenario index (None where a scenario is still to run; a shorter list: the rest are): those
    scenarios are not run again. Each episode draws only from its own streams
    (:class:`EvaluationEpisode`), so with a ``runner`` (worker processes) the records are those of
    this process, episode for episode; its episodes finish in any order, and ``on_step`` hears of
    an episode's steps when it has finished.
    """
    scenarios = list(scenarios) if scenarios is not None else evaluation_scenarios(pipeline, spec)
    records: dict[str, list[dict[str, Any] | None]] = {}
    for name in policies:
        earlier = [None if r is None else dict(r) for r in (done or {}).get(name, [])][: len(scenarios)]
        records[name] = earlier + [None] * (len(scenarios) - len(earlier))
    todo = [EvaluationEpisode(policy=name, index=index, scenario=scenario, seed=spec.seed, max_steps=spec.max_steps,
                              keep_frames=name == frames_for and index < spec.figures)
            for name in policies for index, scenario in enumerate(scenarios) if records[name][index] is None]

    def steps_of(episode: EvaluationEpisode) -> Callable[[StepRecord], None] | None:
        if on_step is None:
            return None
        return lambda record: on_step("evaluate", episode.policy, episode.scenario, record)

    finished: Iterator[tuple[EvaluationEpisode, EpisodeResult]]
    if runner is None:
        finished = ((episode, run_evaluation_episode(pipeline, policies[episode.policy], episode,
                                                     on_step=steps_of(episode))) for episode in todo)
    else:
        finished = runner.run(pipeline, policies, todo)
    results: dict[str, list[tuple[int, EpisodeResult]]] = {name: [] for name in policies}
    for episode, result in finished:
        if runner is not None and on_step is not None:
            for record in result.steps:
                on_step("evaluate", episode.policy, episode.scenario, record)
        results[episode.policy].append((episode.index, result))
        records[episode.policy][episode.index] = result.to_json()
        if on_episode is not None:
            on_episode(episode.policy, episode.index, result)
    return {name: PolicyEvaluation(policy=name, records=[r for r in records[name] if r is not None],
                                   milestones=spec.milestones,
                                   episodes=[result for _, result in sorted(results[name], key=lambda x: x[0])],
                                   progress_name=pipeline.task.progress_metric)
            for name in policies}
