"""``manipipe run``: build a pipeline from a spec and run its protocols into a run directory.

The run directory (printed first) holds ``spec.yaml`` (resolved), ``run.json`` (seed, overrides,
package versions), ``metrics.jsonl`` (one JSON object per transition and per episode),
``summary.json``, ``report.md`` and ``figures/`` (per-episode montages, success-rate curves).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from .errors import InputError
from .interfaces import GraspPolicy
from .pipeline import EpisodeResult, Pipeline, StepRecord
from .protocols import (
    PolicyEvaluation,
    Trainer,
    TrainingResult,
    evaluate,
    evaluation_scenarios,
    target_in_place,
)
from .rundir import atomic_write_text, create_run_dir
from .spec import EvaluateSpec, ResolvedSpec, load_spec
from .types import Scenario

PAPER_RESULTS = {12: 0.767, 18: 0.867}
"""The DLO paper's success rates (DQN, 30 scenarios): 76.7 % within 12 steps, 86.7 % within 18."""
PAPER_TRANSITIONS = 500
"""The DLO paper's training budget: 200 demonstrated and 300 autonomous transitions."""


class MetricsLog:
    """Appends one JSON object per line to ``metrics.jsonl`` (flushed, so a killed run keeps its lines)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._file: IO[str] = path.open("a", encoding="utf-8")

    def write(self, record: dict[str, Any]) -> None:
        """Append ``record``."""
        self._file.write(json.dumps(record, default=_json_default) + "\n")
        self._file.flush()

    def size(self) -> int:
        """Bytes written so far (where a resumed run truncates the file to)."""
        return self._file.tell()

    def close(self) -> None:
        """Close the file."""
        self._file.close()


def _json_default(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    return str(value)


def _progress(total: int, description: str, unit: str) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc=description, unit=unit, file=sys.stderr, dynamic_ncols=True, mininterval=0.5)


def run_spec(spec_path: Path, *, overrides: Sequence[str], out: Path, block: Sequence[str],
             resume: Path | None = None) -> int:
    """Run the spec at ``spec_path`` (or continue the run in ``resume``); returns the process exit code.

    Raises:
        SpecError: the spec or an override is invalid (exit code 2).
        InputError: the spec lacks what a run needs, or ``resume`` is not a run of this spec.
    """
    resolved = load_spec(spec_path, overrides=overrides, block=block)
    spec = resolved.spec
    if spec.simulator is None:
        from manipipe.registry import get_registry

        known = ", ".join(get_registry(block=resolved.block).names("simulator")) or "none installed"
        raise InputError(f"{spec_path}: the spec has no 'simulator' section; `manipipe run` needs one "
                         f"(simulators: {known})")
    if spec.train is None and spec.evaluate is None:
        raise InputError(f"{spec_path}: the spec has neither a 'train' nor an 'evaluate' section: nothing to run")
    if resume is not None:
        run_dir = check_resumable(resume, resolved)
        print(f"run directory: {run_dir} (resumed)", flush=True)
    else:
        run_dir = create_run_dir(resolved, parent=out)
        print(f"run directory: {run_dir}", flush=True)
    summary = run_pipeline(resolved, run_dir, resume=resume is not None)
    print(f"report: {run_dir / 'report.md'}")
    for line in summary.get("headline", []):
        print(line)
    return 0


def check_resumable(run_dir: Path, resolved: ResolvedSpec) -> Path:
    """``run_dir`` when it is a run directory of the same spec (after overrides) as ``resolved``.

    Raises:
        InputError: not a run directory, or one run with another spec (naming the differing fields).
    """
    import yaml

    spec_file = run_dir / "spec.yaml"
    if not spec_file.is_file():
        raise InputError(f"{run_dir}: not a run directory (no spec.yaml); --resume takes a directory that "
                         "`manipipe run` printed")
    try:
        recorded = yaml.safe_load(spec_file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
        raise InputError(f"{spec_file}: unreadable ({type(error).__name__})") from None
    current = resolved.spec.model_dump(mode="json")
    if recorded != current:
        keys = sorted(set(recorded or {}) | set(current))
        differing = [k for k in keys if (recorded or {}).get(k) != current.get(k)]
        raise InputError(f"{run_dir}: was run with another spec (differs in: {', '.join(differing)}); resume it "
                         f"with the same spec file and -o overrides")
    return run_dir


@dataclass
class TrainingJob:
    """One learner trained with the spec's protocol: the main policy or a learning baseline."""

    name: str
    learner: GraspPolicy
    checkpoint: Path
    result: TrainingResult | None = None
    wall_time_s: float = 0.0


def _read_training_checkpoints(jobs: Sequence[TrainingJob]) -> list[dict[str, Any] | None]:
    """Each job's checkpoint payload, or None where it has none yet.

    Raises:
        InputError: a checkpoint is unreadable or belongs to another learner.
    """
    from .checkpoints import read_checkpoint

    payloads: list[dict[str, Any] | None] = []
    for job in jobs:
        payload = read_checkpoint(job.checkpoint) if job.checkpoint.exists() else None
        if payload is not None and payload.get("learner") != job.name:
            raise InputError(f"{job.checkpoint}: a checkpoint of {payload.get('learner')!r}, not of {job.name!r}")
        payloads.append(payload)
    return payloads


def _train_jobs(resolved: ResolvedSpec, pipeline: Pipeline, jobs: Sequence[TrainingJob],
                payloads: Sequence[dict[str, Any] | None], log: MetricsLog) -> None:
    """Train every job in order, checkpointing each; a job with a payload continues from it.

    A finished job's payload restores it without running a transition; an unfinished one goes on
    from its last episode boundary; jobs without one start afresh.
    """
    from .checkpoints import from_safe, to_safe, write_checkpoint

    spec = resolved.spec
    assert spec.train is not None
    for job, payload in zip(jobs, payloads, strict=True):
        previous = float(payload["train_wall_time_s"]) if payload is not None else 0.0
        started = time.perf_counter()
        bar = _progress(spec.train.demonstrations + spec.train.autonomous, f"train {job.name}", "transition")

        def on_step(phase: str, policy: str, scenario: Scenario, record: StepRecord, job: TrainingJob = job,
                    bar: Any = bar) -> None:
            log.write({"type": "transition", "phase": phase, "learner": job.name, "scenario": scenario.name,
                       "goal": scenario.goal.name, **record.to_json()})
            bar.update(1)

        def on_episode(episode: dict[str, Any], job: TrainingJob = job) -> None:
            log.write({"type": "episode", "phase": "train", "learner": job.name, **episode})

        def on_checkpoint(trainer: Trainer, job: TrainingJob = job, previous: float = previous,
                          started: float = started) -> None:
            write_checkpoint(job.checkpoint, {
                "learner": job.name, "trainer": to_safe(trainer.state()), "metrics_bytes": log.size(),
                "train_wall_time_s": previous + time.perf_counter() - started, "spec": spec.model_dump(mode="json")})

        main = job is jobs[0] and bool(spec.train.evaluate_at)
        trainer = Trainer(pipeline, spec.train, learner=job.learner, on_step=on_step, on_episode=on_episode,
                          on_checkpoint=on_checkpoint,
                          evaluate_budget=_budget_evaluator(resolved, pipeline, job, log) if main else None)
        if payload is not None:
            trainer.restore(from_safe(payload["trainer"]))
            bar.update(trainer.result.transitions)
            if not trainer.finished:
                print(f"resuming {job.name} at transition {trainer.result.transitions} (episode {trainer.episode}) "
                      f"from {job.checkpoint}", file=sys.stderr, flush=True)
        job.result = trainer.run()
        bar.close()
        job.wall_time_s = previous + time.perf_counter() - started


def _evaluate_settings(resolved: ResolvedSpec) -> EvaluateSpec:
    """The spec's evaluate section, or its defaults when it has none."""
    return resolved.spec.evaluate if resolved.spec.evaluate is not None else EvaluateSpec.model_validate({})


def _budget_evaluator(resolved: ResolvedSpec, pipeline: Pipeline, job: TrainingJob,
                      log: MetricsLog) -> Any:
    """The ``train.evaluate_at`` evaluation of ``job``'s learner: greedy, on the held-out scenarios."""
    settings = _evaluate_settings(resolved)

    def evaluate_budget(trainer: Trainer) -> list[dict[str, Any]]:
        at = trainer.result.transitions
        scenarios = evaluation_scenarios(pipeline, settings)
        bar = _progress(len(scenarios), f"evaluate {job.name} after {at} transitions", "episode")

        def on_step(phase: str, policy: str, scenario: Scenario, record: StepRecord) -> None:
            log.write({"type": "transition", "phase": "budget", "policy": policy, "after_transitions": at,
                       "scenario": scenario.name, "goal": scenario.goal.name, **record.to_json()})

        def on_episode(name: str, index: int, episode: EpisodeResult) -> None:
            log.write({"type": "episode", "phase": "budget", "policy": name, "after_transitions": at,
                       **episode.to_json()})
            bar.update(1)

        result = evaluate(pipeline, settings, policies={job.name: job.learner}, scenarios=scenarios,
                          on_step=on_step, on_episode=on_episode)[job.name]
        bar.close()
        return result.records

    return evaluate_budget


def budget_curve(training: TrainingResult, final: PolicyEvaluation | None,
                 milestones: Sequence[int]) -> list[dict[str, Any]]:
    """Success of the learner against its training budget: each ``evaluate_at`` evaluation, then the final one.

    Returns:
        One row per evaluation: ``transitions``, ``planned``, ``final`` (the run's main evaluation) and the
        :meth:`PolicyEvaluation.summary` fields.
    """
    rows = []
    for entry in training.budget:
        result = PolicyEvaluation(policy="", records=entry["records"], milestones=milestones)
        rows.append({"transitions": int(entry["transitions"]), "planned": int(entry["planned"]), "final": False,
                     **result.summary()})
    if final is not None:
        rows.append({"transitions": training.transitions, "planned": training.planned, "final": True,
                     **final.summary()})
    return rows


EVALUATION_CHECKPOINT = Path("checkpoints") / "evaluation.json"
"""Where a run keeps the evaluation episodes done so far (plain JSON, written atomically)."""


def _truncate(path: Path, size: int) -> None:
    with path.open("a+b") as handle:
        handle.truncate(size)


def run_pipeline(resolved: ResolvedSpec, run_dir: Path, *, resume: bool = False) -> dict[str, Any]:
    """Train and/or evaluate as the spec says, writing metrics, summary, report and figures to ``run_dir``.

    Training checkpoints to ``run_dir/checkpoints/training*.ckpt`` and evaluation records every
    finished episode in ``checkpoints/evaluation.json``; with ``resume`` the metrics log is cut back
    to the last checkpoint and the run continues from there with the same numbers.
    """
    from .checkpoints import CHECKPOINT_NAME

    spec = resolved.spec
    started = time.perf_counter()
    pipeline = Pipeline(resolved)
    log_path = run_dir / "metrics.jsonl"
    summary: dict[str, Any] = {"name": spec.name, "seed": spec.seed, "run_dir": str(run_dir)}
    training: TrainingResult | None = None
    evaluations: dict[str, PolicyEvaluation] = {}
    figures: list[str] = []
    main_name = spec.policy.plugin if spec.policy else "policy"
    baselines: dict[str, GraspPolicy] = {}
    for name in spec.evaluate.baselines if spec.evaluate is not None else []:
        if name != main_name and name not in baselines:
            baselines[name] = pipeline.build_policy(name)
    jobs: list[TrainingJob] = []
    if spec.train is not None:
        jobs = [TrainingJob(main_name, pipeline.policy, run_dir / CHECKPOINT_NAME)]
        jobs += [TrainingJob(name, policy, run_dir / CHECKPOINT_NAME.with_name(f"training-{name}.ckpt"))
                 for name, policy in baselines.items() if policy.learns]
    payloads: list[dict[str, Any] | None] = [None] * len(jobs)
    evaluation_state: dict[str, Any] | None = None
    if resume:  # cut the log back to the last checkpoint: what a killed run wrote after it is redone
        payloads = _read_training_checkpoints(jobs)
        evaluation_state = _read_evaluation_checkpoint(run_dir / EVALUATION_CHECKPOINT)
        written = [p for p in payloads if p is not None]
        keep = (int(evaluation_state["metrics_bytes"]) if evaluation_state is not None
                else int(written[-1]["metrics_bytes"]) if written else 0)
        _truncate(log_path, keep)
    log = MetricsLog(log_path)
    try:
        if jobs:
            _train_jobs(resolved, pipeline, jobs, payloads, log)
            training = jobs[0].result
            assert training is not None
            summary["train"] = _training_summary(jobs[0])
            if pipeline.policy.learns:
                summary["train"]["checkpoint"] = pipeline.policy.save(run_dir / "policy.ckpt").name
            if len(jobs) > 1:
                summary["baseline_training"] = {job.name: _training_summary(job) for job in jobs[1:]}
                for job in jobs[1:]:
                    job.learner.save(run_dir / f"policy-{job.name}.ckpt")
            if training.metrics:
                from .figures import training_curves

                path = training_curves(training.metrics, run_dir / "figures" / "training_curves.png",
                                       title=f"{spec.name}: training of {main_name}")
                figures.append(str(path.relative_to(run_dir)))
        if spec.evaluate is not None:
            evaluations, episode_figures, wall = _evaluate_with_checkpoints(
                resolved, pipeline, {main_name: pipeline.policy, **baselines}, run_dir, log, evaluation_state)
            summary["evaluate"] = {name: result.summary() for name, result in evaluations.items()}
            summary["evaluate_wall_time_s"] = round(wall, 2)
            figures += episode_figures
            scenarios = evaluation_scenarios(pipeline, spec.evaluate)
            in_place = target_in_place(pipeline, scenarios)
            threshold = float(getattr(pipeline.task.config, "success_threshold", 0.9))
            solvable = sum(r > threshold for r in in_place)
            collected = all(getattr(s.goal, "mask", None) is not None for s in scenarios)
            summary["target_in_place"] = {"rho": [round(r, 4) for r in in_place], "threshold": threshold,
                                          "solvable": solvable, "collected": collected}
            # A collected target is a configuration the rope held, so it bounds nothing below 100 %.
            figures += write_figures(run_dir, evaluations, max_steps=spec.evaluate.max_steps,
                                     ceiling=None if collected else solvable / max(1, len(in_place)))
        if training is not None and training.budget:
            from .figures import training_budget_curve

            curve = budget_curve(training, evaluations.get(main_name), _evaluate_settings(resolved).milestones)
            summary["train"]["budget_curve"] = [{k: v for k, v in row.items() if k != "policy"} for row in curve]
            milestones = [str(m) for m in _evaluate_settings(resolved).milestones]
            path = training_budget_curve(
                curve, run_dir / "figures" / "budget_curve.png",
                title=f"{spec.name}: {main_name} against its training budget",
                references={f"paper <{m}": (PAPER_TRANSITIONS, rate) for m, rate in PAPER_RESULTS.items()
                            if str(m) in milestones})
            figures.append(str(path.relative_to(run_dir)))
        summary["figures"] = figures
    finally:
        log.close()
        pipeline.close()
    summary["wall_time_s"] = round(time.perf_counter() - started, 2)
    summary["headline"] = headline(evaluations)
    atomic_write_text(run_dir / "summary.json", json.dumps(summary, indent=2, default=_json_default) + "\n")
    atomic_write_text(run_dir / "report.md", report_markdown(resolved, summary, training, evaluations))
    return summary


def _read_evaluation_checkpoint(path: Path) -> dict[str, Any] | None:
    """The evaluation checkpoint's content, or None when there is none.

    Raises:
        InputError: it exists but is not an evaluation checkpoint.
    """
    if not path.exists():
        return None
    try:
        state = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InputError(f"{path}: not a readable evaluation checkpoint ({type(error).__name__})") from None
    if not isinstance(state, dict) or state.get("format") != "manipipe.evaluation" or "records" not in state:
        raise InputError(f"{path}: not a manipipe evaluation checkpoint")
    return state


def _evaluate_with_checkpoints(resolved: ResolvedSpec, pipeline: Pipeline, policies: dict[str, GraspPolicy],
                               run_dir: Path, log: MetricsLog, state: dict[str, Any] | None,
                               ) -> tuple[dict[str, PolicyEvaluation], list[str], float]:
    """Evaluate ``policies`` (the first is the main one), recording every finished episode for resumption.

    Returns the evaluations, the per-episode figures (written as soon as an episode ends) and the
    evaluation wall time (including what a resumed run had spent before).
    """
    spec = resolved.spec
    assert spec.evaluate is not None
    main = next(iter(policies))
    scenarios = evaluation_scenarios(pipeline, spec.evaluate)
    records: dict[str, list[dict[str, Any]]] = {name: [] for name in policies}
    figures: list[str] = []
    previous = 0.0
    if state is not None:
        records.update({name: list(r) for name, r in state["records"].items() if name in policies})
        figures = list(state.get("figures", []))
        previous = float(state.get("wall_time_s", 0.0))
        pipeline.perception_rng.bit_generator.state = state["perception_rng"]
    done_count = sum(len(r) for r in records.values())
    bar = _progress(len(scenarios) * len(policies), "evaluate", "episode")
    bar.update(done_count)
    started = time.perf_counter()

    def on_step(phase: str, policy: str, scenario: Scenario, record: StepRecord) -> None:
        log.write({"type": "transition", "phase": phase, "policy": policy, "scenario": scenario.name,
                   "goal": scenario.goal.name, **record.to_json()})

    def on_episode(name: str, index: int, episode: EpisodeResult) -> None:
        log.write({"type": "episode", "phase": "evaluate", "policy": name, **episode.to_json()})
        if episode.frames:
            figures.extend(episode_figures(run_dir, episode, policy=name))
        records[name].append(episode.to_json())
        bar.update(1)
        atomic_write_text(run_dir / EVALUATION_CHECKPOINT, json.dumps({
            "format": "manipipe.evaluation", "records": records, "figures": figures,
            "metrics_bytes": log.size(), "perception_rng": pipeline.perception_rng.bit_generator.state,
            "wall_time_s": previous + time.perf_counter() - started}))

    (run_dir / EVALUATION_CHECKPOINT).parent.mkdir(parents=True, exist_ok=True)
    evaluations = evaluate(pipeline, spec.evaluate, policies=policies, scenarios=scenarios, frames_for=main,
                           on_step=on_step, on_episode=on_episode, done=records)
    bar.close()
    return evaluations, figures, previous + time.perf_counter() - started


def _training_summary(job: TrainingJob) -> dict[str, Any]:
    assert job.result is not None
    return {"transitions": job.result.transitions, "episodes": len(job.result.episodes),
            "planned_transitions": job.result.planned, "wall_time_s": round(job.wall_time_s, 2),
            "transitions_per_s": round(job.result.transitions / max(job.wall_time_s, 1e-9), 3)}


def success_rates(result: PolicyEvaluation, max_steps: int) -> list[float]:
    """Fraction solved within k steps, for k = 1 .. max_steps."""
    return [result.success_within(k) for k in range(1, max_steps + 1)]


def episode_figures(run_dir: Path, episode: EpisodeResult, *, policy: str) -> list[str]:
    """An episode's Fig. 4-style montage (with the Q-value map when the policy has one) and its binarized sequence."""
    from .figures import binarized_sequence, episode_montage

    figures = run_dir / "figures"
    outcome = f"solved in {episode.steps_to_success} steps" if episode.success else \
        f"not solved ({episode.failure}), rho={episode.final_rho:.2f}"
    montage = episode_montage(episode.frames, figures / f"{episode.scenario.name}_{policy}.png",
                              title=f"{policy} on {episode.scenario.name} (target {episode.scenario.goal.name}): "
                                    f"{outcome}")
    sequence = binarized_sequence(episode.frames, figures / f"{episode.scenario.name}_{policy}_sequence.png",
                                  title=f"{policy}, {episode.scenario.name}: {outcome}")
    return [str(montage.relative_to(run_dir)), str(sequence.relative_to(run_dir))]


def write_figures(run_dir: Path, evaluations: dict[str, PolicyEvaluation], *, max_steps: int,
                  ceiling: float | None = None) -> list[str]:
    """The success-rate-versus-step-budget curve of every policy beside the paper's (and the ceiling); its path."""
    from .figures import success_curve

    curves = {name: success_rates(result, max_steps) for name, result in evaluations.items()}
    references = {f"paper DQN <{k}": (k, rate) for k, rate in PAPER_RESULTS.items() if k <= max_steps}
    path = success_curve(curves, run_dir / "figures" / "success_rate.png", references=references, ceiling=ceiling)
    return [str(path.relative_to(run_dir))]


def scenario_table(evaluations: dict[str, PolicyEvaluation]) -> list[str]:
    """Markdown lines: per scenario and target, each policy's steps to success (or its final rho)."""
    names = list(evaluations)
    first = evaluations[names[0]].records if names else []
    if not first:
        return []
    lines = ["### Per scenario", "", "Steps to rho > threshold, or `-` with the final rho when not solved.", "",
             "| scenario | target | " + " | ".join(f"`{n}`" for n in names) + " |",
             "|" + " --- |" * (2 + len(names))]
    for index, record in enumerate(first):
        cells = []
        for name in names:
            records = evaluations[name].records
            if index >= len(records):
                cells.append("")
                continue
            r = records[index]
            cells.append(str(r["steps_to_success"]) if r["success"] else f"- ({r['final_rho']:.2f})")
        lines.append(f"| {record['scenario']} | {record['goal']} | " + " | ".join(cells) + " |")
    lines.append("")
    return lines


def headline(evaluations: dict[str, PolicyEvaluation]) -> list[str]:
    """One line per evaluated policy: success within each milestone."""
    lines = []
    for name, result in evaluations.items():
        rates = ", ".join(f"{result.success_within(m):.1%} within {m}" for m in result.milestones)
        lines.append(f"{name}: {rates} steps ({len(result.records)} scenarios)")
    return lines


def budget_lines(curve: Sequence[dict[str, Any]], figures: Sequence[str]) -> list[str]:
    """The report's "success against training budget" table (``train.evaluate_at``), or nothing."""
    if not curve:
        return []
    milestones = list(curve[0]["success_within"])
    header = ["training transitions", "of them planned", *[f"within {m} steps" for m in milestones], "final rho",
              "void grasps"]
    lines = ["### Success against training budget", "",
             "The learner evaluated greedily on the same held-out scenarios during training (`train.evaluate_at`, "
             "at the first episode boundary at or after each count) and at the end (the evaluation below). "
             "Acted transitions; the planned ones (`train.learn_from_plans`) are counted apart.", "",
             "| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for row in curve:
        rates = [f"{row['success_within'][m]:.1%}" for m in milestones]
        label = f"{row['transitions']}" + (" (end)" if row["final"] else "")
        rho = "-" if row["mean_final_rho"] is None else f"{row['mean_final_rho']:.3f}"
        lines.append(f"| {label} | {row['planned']} | " + " | ".join(rates) + f" | {rho} | {row['void_grasps']} |")
    lines.append("")
    if "figures/budget_curve.png" in figures:
        lines += ["![success against training budget](figures/budget_curve.png)", ""]
    return lines


def report_markdown(resolved: ResolvedSpec, summary: dict[str, Any], training: TrainingResult | None,
                    evaluations: dict[str, PolicyEvaluation]) -> str:
    """The run's report: set-up, training, evaluation tables against the paper, figures."""
    spec = resolved.spec
    lines = [f"# {spec.name}", "", spec.description or "", "",
             f"- spec: `{resolved.file}` (resolved copy: `spec.yaml`), seed {spec.seed}",
             f"- overrides: {', '.join(f'`{o}`' for o in resolved.overrides) or 'none'}",
             f"- wall time: {summary['wall_time_s']} s", ""]
    components = [(section, getattr(spec, section)) for section in
                  ("simulator", "perception", "representation", "policy", "release", "task", "planner")]
    lines += ["| stage | component |", "| --- | --- |"]
    lines += [f"| {section} | `{c.plugin}` |" for section, c in components if c is not None]
    lines.append("")
    if training is not None and "train" in summary:
        t = summary["train"]
        tr = spec.train
        assert tr is not None
        phases = (f"{tr.demonstrations} demonstrations by `{tr.demonstrator}` then {tr.autonomous} autonomous "
                  f"transitions, {tr.updates_per_transition} gradient update(s) per transition; targets change every "
                  f"{tr.change_target_every} transitions or when rho reaches the threshold "
                  f"({tr.threshold_start} rising by {tr.threshold_step} every {tr.threshold_every} "
                  f"to {tr.threshold_end})")
        lines += ["## Training", "",
                  f"{t['transitions']} transitions in {t['episodes']} episodes, training wall time "
                  f"{t['wall_time_s']} s ({t['transitions_per_s']} transitions/s): {phases}.", ""]
        if t.get("planned_transitions"):
            lines += [f"Learned also from {t['planned_transitions']} transitions the demonstrator simulated while "
                      f"planning (`train.learn_from_plans`): {t['transitions'] + t['planned_transitions']} "
                      f"environment transitions in all, beyond the paper's budget of acted transitions.", ""]
        for name, b in summary.get("baseline_training", {}).items():
            lines += [f"Baseline `{name}` trained with the same protocol: {b['transitions']} transitions, "
                      f"{b['wall_time_s']} s.", ""]
        if "figures/training_curves.png" in summary.get("figures", []):
            lines += ["![training curves](figures/training_curves.png)", ""]
        lines += budget_lines(t.get("budget_curve", []), summary.get("figures", []))
    if evaluations:
        ev = spec.evaluate
        assert ev is not None
        lines += ["## Evaluation", "",
                  f"{ev.scenarios} held-out scenarios (seed {ev.seed}), at most {ev.max_steps} steps, success when "
                  "the overlap score exceeds the task's threshold.", ""]
        header = ["policy", *[f"within {m} steps" for m in ev.milestones], "mean steps (solved)", "final rho",
                  "failures", "void grasps", "perception failures"]
        lines += ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
        for name, result in evaluations.items():
            s = result.summary()
            failures = ", ".join(f"{k}: {v}" for k, v in sorted(s["failures"].items())) or "none"
            mean_steps = "-" if s["mean_steps_to_success"] is None else f"{s['mean_steps_to_success']:.1f}"
            rates = [f"{result.success_within(m):.1%} ({round(result.success_within(m) * len(result.records))}/"
                     f"{len(result.records)})" for m in ev.milestones]
            lines.append(f"| `{name}` | " + " | ".join(rates) + f" | {mean_steps} | {s['mean_final_rho']:.3f} | "
                         f"{failures} | {s['void_grasps']} | {s['perception_failures']} |")
        paper = [f"{PAPER_RESULTS[m]:.1%}" if m in PAPER_RESULTS else "-" for m in ev.milestones]
        lines.append("| paper (DQN, real robot, < N steps) | " + " | ".join(paper)
                     + " | - | - | tangled: 4/30 | - | - |")
        lines.append("")
        if spec.policy is not None and spec.policy.plugin in evaluations:
            main = evaluations[spec.policy.plugin]
            ours = ", ".join(f"{main.success_within(m):.1%} within {m}" for m in ev.milestones)
            trained = (f" after {summary['train']['transitions']} training transitions "
                       f"(training wall time {summary['train']['wall_time_s']} s)") if "train" in summary else ""
            gaps = ", ".join(f"{(main.success_within(m) - PAPER_RESULTS[m]) * 100:+.1f} points within {m}"
                             for m in ev.milestones if m in PAPER_RESULTS)
            lines += [f"Paper (DQN, 200 + 300 transitions, 30 scenarios): 76.7 % within 12 (< 12 steps), 86.7 % "
                      f"within 18. Ours, `{spec.policy.plugin}`{trained}: {ours}"
                      + (f" ({gaps} against the paper)." if gaps else "."), ""]
        if "target_in_place" in summary:
            tip = summary["target_in_place"]
            relaid = (f"a rope laid out along each scenario's target path and let settle scores rho > "
                      f"{tip['threshold']} in {tip['solvable']}/{len(tip['rho'])} scenarios (mean rho "
                      f"{sum(tip['rho']) / max(1, len(tip['rho'])):.3f})")
            if tip.get("collected"):
                lines += [f"Every target was collected from the simulated rope (a configuration it held, seen through "
                          f"the pipeline's perception), so every scenario is solvable. As a measure of how sensitive "
                          f"the threshold is to millimetres of settling: {relaid}.", ""]
            else:
                lines += [f"Reachable at best: {relaid}; no policy can solve more.", ""]
        lines += scenario_table(evaluations)
        lines += ["## Figures", ""]
        lines += [f"![{Path(f).stem}]({f})" for f in summary.get("figures", [])
                  if "training_curves" not in f and "budget_curve" not in f]
        lines.append("")
    return "\n".join(lines)
