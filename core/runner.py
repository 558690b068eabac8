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
from .pipeline import Pipeline, StepRecord
from .protocols import PolicyEvaluation, Trainer, TrainingResult, evaluate, evaluation_scenarios
from .rundir import atomic_write_text, create_run_dir
from .spec import ResolvedSpec, load_spec
from .types import Scenario

PAPER_RESULTS = {12: 0.767, 18: 0.867}
"""The DLO paper's success rates (DQN, 30 scenarios): 76.7 % within 12 steps, 86.7 % within 18."""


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


def _train_jobs(resolved: ResolvedSpec, pipeline: Pipeline, jobs: Sequence[TrainingJob], log_path: Path, *,
                resume: bool) -> MetricsLog:
    """Train every job in order, checkpointing each; with ``resume`` continue where a killed run stopped.

    On resume the metrics log is cut back to where the last written checkpoint left it; the jobs
    before that one are restored (finished) from their checkpoints, that one continues, the later
    ones start afresh. Returns the open metrics log.
    """
    from .checkpoints import from_safe, read_checkpoint, to_safe, write_checkpoint

    spec = resolved.spec
    assert spec.train is not None
    payloads: list[dict[str, Any] | None] = [None] * len(jobs)
    if resume:
        existing = [k for k, job in enumerate(jobs) if job.checkpoint.exists()]
        for k in existing:
            payloads[k] = read_checkpoint(job_path := jobs[k].checkpoint)
            if payloads[k] is not None and payloads[k].get("learner") != jobs[k].name:  # type: ignore[union-attr]
                raise InputError(f"{job_path}: a checkpoint of {payloads[k].get('learner')!r}, "  # type: ignore[union-attr]
                                 f"not of {jobs[k].name!r}")
        last = payloads[existing[-1]] if existing else None
        keep = int(last["metrics_bytes"]) if last is not None else 0
        with log_path.open("a+b") as handle:  # drop what a killed run wrote after its last checkpoint
            handle.truncate(keep)
    log = MetricsLog(log_path)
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

        trainer = Trainer(pipeline, spec.train, learner=job.learner, on_step=on_step, on_episode=on_episode,
                          on_checkpoint=on_checkpoint)
        if payload is not None:
            trainer.restore(from_safe(payload["trainer"]))
            bar.update(trainer.result.transitions)
            if not trainer.finished:
                print(f"resuming {job.name} at transition {trainer.result.transitions} (episode {trainer.episode}) "
                      f"from {job.checkpoint}", file=sys.stderr, flush=True)
        job.result = trainer.run()
        bar.close()
        job.wall_time_s = previous + time.perf_counter() - started
    return log


def run_pipeline(resolved: ResolvedSpec, run_dir: Path, *, resume: bool = False) -> dict[str, Any]:
    """Train and/or evaluate as the spec says, writing metrics, summary, report and figures to ``run_dir``.

    Training checkpoints to ``run_dir/checkpoints/training.ckpt``; with ``resume`` it continues from there.
    """
    spec = resolved.spec
    started = time.perf_counter()
    pipeline = Pipeline(resolved)
    log_path = run_dir / "metrics.jsonl"
    log: MetricsLog | None = None
    summary: dict[str, Any] = {"name": spec.name, "seed": spec.seed, "run_dir": str(run_dir)}
    training: TrainingResult | None = None
    evaluations: dict[str, PolicyEvaluation] = {}
    figures: list[str] = []
    try:
        main_name = spec.policy.plugin if spec.policy else "policy"
        baselines: dict[str, GraspPolicy] = {}
        for name in spec.evaluate.baselines if spec.evaluate is not None else []:
            if name != main_name and name not in baselines:
                baselines[name] = pipeline.build_policy(name)
        if spec.train is not None:
            from .checkpoints import CHECKPOINT_NAME

            jobs = [TrainingJob(main_name, pipeline.policy, run_dir / CHECKPOINT_NAME)]
            jobs += [TrainingJob(name, policy, run_dir / CHECKPOINT_NAME.with_name(f"training-{name}.ckpt"))
                     for name, policy in baselines.items() if policy.learns]
            log = _train_jobs(resolved, pipeline, jobs, log_path, resume=resume)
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
        elif resume:
            with log_path.open("a+b") as handle:
                handle.truncate(0)
        if log is None:
            log = MetricsLog(log_path)
        if spec.evaluate is not None:
            policies = {main_name: pipeline.policy, **baselines}
            main = main_name
            scenarios = evaluation_scenarios(pipeline, spec.evaluate)
            bar = _progress(len(scenarios) * len(policies), "evaluate", "episode")
            eval_log = log

            def on_eval(phase: str, policy: str, scenario: Scenario, record: StepRecord) -> None:
                eval_log.write({"type": "transition", "phase": phase, "scenario": scenario.name,
                                "goal": scenario.goal.name, **record.to_json()})
                if record.terminated or record.truncated:
                    bar.update(1)

            t0 = time.perf_counter()
            evaluations = evaluate(pipeline, spec.evaluate, policies=policies, scenarios=scenarios,
                                   frames_for=main, on_step=on_eval)
            bar.close()
            for name, result in evaluations.items():
                for episode in result.episodes:
                    log.write({"type": "episode", "phase": "evaluate", "policy": name, **episode.to_json()})
            summary["evaluate"] = {name: result.summary() for name, result in evaluations.items()}
            summary["evaluate_wall_time_s"] = round(time.perf_counter() - t0, 2)
            figures += write_figures(run_dir, evaluations, main=main, max_steps=spec.evaluate.max_steps)
        summary["figures"] = figures
    finally:
        if log is not None:
            log.close()
        pipeline.close()
    summary["wall_time_s"] = round(time.perf_counter() - started, 2)
    summary["headline"] = headline(evaluations)
    atomic_write_text(run_dir / "summary.json", json.dumps(summary, indent=2, default=_json_default) + "\n")
    atomic_write_text(run_dir / "report.md", report_markdown(resolved, summary, training, evaluations))
    return summary


def _training_summary(job: TrainingJob) -> dict[str, Any]:
    assert job.result is not None
    return {"transitions": job.result.transitions, "episodes": len(job.result.episodes),
            "wall_time_s": round(job.wall_time_s, 2),
            "transitions_per_s": round(job.result.transitions / max(job.wall_time_s, 1e-9), 3)}


def success_rates(result: PolicyEvaluation, max_steps: int) -> list[float]:
    """Fraction solved within k steps, for k = 1 .. max_steps."""
    return [result.success_within(k) for k in range(1, max_steps + 1)]


def write_figures(run_dir: Path, evaluations: dict[str, PolicyEvaluation], *, main: str, max_steps: int,
                  ) -> list[str]:
    """Montages of the main policy's first episodes and the success-rate curve; returns their paths."""
    from .figures import binarized_sequence, episode_montage, success_curve

    figures = run_dir / "figures"
    written: list[str] = []
    for episode in evaluations[main].episodes:
        if episode.frames:
            outcome = f"solved in {episode.steps_to_success} steps" if episode.success else \
                f"not solved ({episode.failure}), rho={episode.final_rho:.2f}"
            path = episode_montage(episode.frames, figures / f"{episode.scenario.name}_{main}.png",
                                   title=f"{main} on {episode.scenario.name} (target {episode.scenario.goal.name}): "
                                         f"{outcome}")
            written.append(str(path.relative_to(run_dir)))
            path = binarized_sequence(episode.frames, figures / f"{episode.scenario.name}_{main}_sequence.png",
                                      title=f"{main}, {episode.scenario.name}: {outcome}")
            written.append(str(path.relative_to(run_dir)))
    curves = {name: success_rates(result, max_steps) for name, result in evaluations.items()}
    references = {f"paper DQN <{k}": (k, rate) for k, rate in PAPER_RESULTS.items() if k <= max_steps}
    path = success_curve(curves, figures / "success_rate.png", references=references)
    written.append(str(path.relative_to(run_dir)))
    return written


def headline(evaluations: dict[str, PolicyEvaluation]) -> list[str]:
    """One line per evaluated policy: success within each milestone."""
    lines = []
    for name, result in evaluations.items():
        rates = ", ".join(f"{result.success_within(m):.1%} within {m}" for m in result.milestones)
        lines.append(f"{name}: {rates} steps ({len(result.episodes)} scenarios)")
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
        for name, b in summary.get("baseline_training", {}).items():
            lines += [f"Baseline `{name}` trained with the same protocol: {b['transitions']} transitions, "
                      f"{b['wall_time_s']} s.", ""]
        if "figures/training_curves.png" in summary.get("figures", []):
            lines += ["![training curves](figures/training_curves.png)", ""]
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
            rates = [f"{result.success_within(m):.1%} ({round(result.success_within(m) * len(result.episodes))}/"
                     f"{len(result.episodes)})" for m in ev.milestones]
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
            lines += [f"Paper (DQN, 200 + 300 transitions, 30 scenarios): 76.7 % within 12 (< 12 steps), 86.7 % "
                      f"within 18. Ours, `{spec.policy.plugin}`{trained}: {ours}.", ""]
        lines += ["## Figures", ""]
        lines += [f"![{Path(f).stem}]({f})" for f in summary.get("figures", []) if "training_curves" not in f]
        lines.append("")
    return "\n".join(lines)
