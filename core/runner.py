"""``manipipe run``: build a pipeline from a spec and run its protocols into a run directory.

The run directory (printed first) holds ``spec.yaml`` (resolved), ``run.json`` (seed, overrides,
package versions), ``metrics.jsonl`` (one JSON object per transition and per episode),
``summary.json``, ``report.md`` and ``figures/`` (per-episode montages, success-rate curves).
"""

from __future__ import annotations

import contextlib
import json
import shlex
import shutil
import signal
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from .episode import EpisodeResult, StepRecord
from .errors import InputError
from .interfaces import GraspPolicy
from .pipeline import Pipeline
from .protocols import (
    EpisodeRunner,
    PolicyEvaluation,
    StopRequest,
    Trainer,
    TrainingResult,
    TrainingStopped,
    evaluate,
    evaluation_scenarios,
)
from .report import headline, protocol_headline, report_markdown, success_rates, write_success_figure
from .rundir import atomic_write_text, check_output_directory, create_run_dir
from .spec import EvaluateSpec, ResolvedSpec, check_runnable, load_spec
from .types import Scenario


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

    # shown after a second: a run refused on bad input before it computed anything prints its one line alone
    return tqdm(total=total, desc=description, unit=unit, file=sys.stderr, dynamic_ncols=True, mininterval=0.5,
                delay=1.0)


def run_spec(spec_path: Path, *, overrides: Sequence[str], out: Path, block: Sequence[str],
             resume: Path | None = None, demonstrations: Path | None = None, workers: int = 1) -> int:
    """Run the spec at ``spec_path`` (or continue the run in ``resume``); returns the process exit code.

    Raises:
        SpecError: the spec or an override is invalid (exit code 2).
        InputError: the spec lacks what a run needs, or ``resume`` is not a run of this spec.
    """
    resolved = load_spec(spec_path, overrides=overrides, block=block)
    spec = resolved.spec
    check_runnable(resolved)
    if spec.ablate is not None:
        from .ablation import plan_ablation

        plan_ablation(spec_path, overrides=overrides, block=block)  # its cells are checked as validate checks them
        print(f"{spec_path}: note: its ablate section is run by `manipipe ablate`; `manipipe run` runs the spec as "
              "written", file=sys.stderr, flush=True)
    if demonstrations is not None:
        from .demonstrations import demonstration_path

        recording = demonstration_path(demonstrations, spec.model_dump(mode="json"))
        if recording.exists() and not recording.is_file():
            raise InputError(f"--demonstrations {demonstrations}: {recording.name} there is not a file, not a "
                             "demonstrations recording")
        if not recording.exists():  # it will be recorded there: the folder must take it before anything runs
            check_output_directory(demonstrations, option="--demonstrations", what="the demonstrations recording")
    if resume is not None:
        run_dir = check_resumable(resume, resolved)
        print(f"run directory: {run_dir} (resumed)", flush=True)
    else:
        made = _first_missing(out)  # the folder this run makes (out or one above it), or None
        run_dir = create_run_dir(resolved, parent=out)
        print(f"run directory: {run_dir}", flush=True)
    try:
        try:
            summary = run_pipeline(resolved, run_dir, resume=resume is not None, demonstrations=demonstrations,
                                   workers=workers)
        except InputError:  # bad input found only now: a new run that computed nothing leaves no directory
            if resume is None and not computed(run_dir):
                remove_run_dir(run_dir, made=made)
            raise
        except Exception as error:  # Ctrl-C inside an import that turns it into an ImportError (mujoco's)
            if interrupted_by(error) is None:
                raise
            raise KeyboardInterrupt from None
    except KeyboardInterrupt as stopped:
        blocked = [b for b in block if b not in resolved.spec.plugins.block]
        words = ["manipipe", *[w for b in blocked for w in ("-p", f"no:{b}")], "run", str(spec_path),
                 *[w for o in overrides for w in ("-o", o)], "--resume", str(run_dir),
                 *(["--demonstrations", str(demonstrations)] if demonstrations is not None else []),
                 *(["--workers", str(workers)] if workers != 1 else [])]
        command = " ".join(shlex.quote(w) for w in words)
        if isinstance(stopped, TrainingStopped):
            print(f"manipipe: interrupted; checkpoint written after {stopped.transitions} training transitions; "
                  f"continue with: {command}", file=sys.stderr, flush=True)
            return 130
        kept = kept_after_interrupt(run_dir)
        if kept is None:
            print(f"manipipe: interrupted before any checkpoint or finished episode: nothing is kept (a resumed run "
                  f"starts from transition 0); run it again, or continue with: {command}", file=sys.stderr,
                  flush=True)
        else:
            print(f"manipipe: interrupted; {kept} kept; continue with: {command}", file=sys.stderr, flush=True)
        return 130
    print(f"report: {run_dir / 'report.md'}")
    for line in summary.get("headline", []):
        print(line)
    return 0


def interrupted_by(error: BaseException) -> KeyboardInterrupt | None:
    """The :class:`KeyboardInterrupt` behind ``error`` (its causes and contexts), or None."""
    seen: set[int] = set()
    current: BaseException | None = error
    while current is not None and id(current) not in seen:
        if isinstance(current, KeyboardInterrupt):
            return current
        seen.add(id(current))
        current = current.__cause__ or current.__context__
    return None


def _first_missing(path: Path) -> Path | None:
    """The outermost folder of ``path`` that does not exist yet (what making ``path`` makes first), or None."""
    missing = None
    for folder in (path, *path.parents):
        if folder.exists():
            break
        missing = folder
    return missing


def remove_run_dir(run_dir: Path, *, made: Path | None) -> None:
    """Remove ``run_dir`` and the empty folders above it up to ``made`` (those the run made), as if never run."""
    shutil.rmtree(run_dir, ignore_errors=True)
    if made is None:
        return
    folder = run_dir.parent
    while True:
        try:
            folder.rmdir()  # only an empty folder
        except OSError:
            return
        if folder == made or folder == folder.parent:
            return
        folder = folder.parent


def computed(run_dir: Path) -> bool:
    """Whether a run in ``run_dir`` has computed anything: a transition or episode logged, a checkpoint written."""
    log = run_dir / "metrics.jsonl"
    if log.is_file() and log.stat().st_size > 0:
        return True
    checkpoints = run_dir / "checkpoints"
    return checkpoints.is_dir() and any(checkpoints.iterdir())


def kept_after_interrupt(run_dir: Path) -> str | None:
    """What an interrupted run in ``run_dir`` keeps for ``--resume`` (in words), or None when nothing is kept."""
    checkpoints = run_dir / "checkpoints"
    kept = []
    training = sorted(checkpoints.glob("training*.ckpt")) if checkpoints.is_dir() else []
    if training:
        kept.append("the last training checkpoint" if len(training) == 1 else
                    f"the last checkpoints of {len(training)} trainings")
    episodes = 0
    for path in sorted(checkpoints.glob("evaluation*.json")) if checkpoints.is_dir() else []:
        try:
            records = json.loads(path.read_text(encoding="utf-8")).get("records", {})
            episodes += sum(r is not None for rs in records.values() for r in rs)
        except (OSError, ValueError, AttributeError, TypeError):
            continue
    if episodes:
        kept.append(f"{episodes} finished evaluation episode{'s' if episodes != 1 else ''}")
    return " and ".join(kept) or None


@contextlib.contextmanager
def stop_on_signals(stop: StopRequest) -> Iterator[None]:
    """SIGINT and SIGTERM during the block stop a run without losing what it computed.

    While ``stop.graceful`` (training), the first asks the trainer to stop at its next checkpointable
    episode boundary (it writes a checkpoint there); otherwise, or the second time,
    :class:`KeyboardInterrupt` at once (an evaluation keeps every finished episode). Outside the main
    thread (where Python allows no handler) the block runs as it is.
    """

    def handle(signum: int, frame: Any) -> None:
        del frame
        if stop.graceful and not stop.requested:
            stop.requested = True
            print(f"manipipe: {signal.Signals(signum).name}: stopping at the end of this episode to write a "
                  "checkpoint (again to stop at once)", file=sys.stderr, flush=True)
            return
        raise KeyboardInterrupt

    try:
        previous = {sig: signal.signal(sig, handle) for sig in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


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
                payloads: Sequence[dict[str, Any] | None], log: MetricsLog, *,
                demonstrations: Path | None = None, stop: StopRequest | None = None,
                runner: EpisodeRunner | None = None) -> None:
    """Train every job in order, checkpointing each; a job with a payload continues from it.

    A finished job's payload restores it without running a transition; an unfinished one goes on
    from its last episode boundary; jobs without one start afresh. With ``demonstrations`` every
    job replays the recorded demonstration phase (the first records it when there is none).
    """
    from .checkpoints import from_safe, to_safe, write_checkpoint
    from .demonstrations import DemonstrationLog, demonstration_key, demonstration_path

    spec = resolved.spec
    assert spec.train is not None
    dumped = spec.model_dump(mode="json")
    for job, payload in zip(jobs, payloads, strict=True):
        replay: DemonstrationLog | None = None
        record: DemonstrationLog | None = None
        log_path = demonstration_path(demonstrations, dumped) if demonstrations is not None else None
        if log_path is not None and spec.train.demonstrations > 0:
            if log_path.exists():
                replay = DemonstrationLog.load(log_path, key=demonstration_key(dumped))
                print(f"{job.name}: replaying {replay.transitions} recorded demonstrations from {log_path}",
                      file=sys.stderr, flush=True)
            else:
                record = DemonstrationLog(key=demonstration_key(dumped))

        def on_recorded(recorded: DemonstrationLog, path: Path | None = log_path) -> None:
            assert path is not None
            recorded.save(path)
            print(f"recorded the demonstrations in {path}", file=sys.stderr, flush=True)
        previous = float(payload["train_wall_time_s"]) if payload is not None else 0.0
        started = time.perf_counter()
        bars: list[Any] = []  # the progress bar, made once the checkpoint (if any) is restored: bad input prints alone

        def on_step(phase: str, policy: str, scenario: Scenario, record: StepRecord, job: TrainingJob = job,
                    bars: list[Any] = bars) -> None:
            log.write({"type": "transition", "phase": phase, "learner": job.name, "scenario": scenario.name,
                       "goal": scenario.goal.name, **record.to_json()})
            bars[0].update(1)

        def on_episode(episode: dict[str, Any], job: TrainingJob = job) -> None:
            log.write({"type": "episode", "phase": "train", "learner": job.name, **episode})

        def on_checkpoint(trainer: Trainer, job: TrainingJob = job, previous: float = previous,
                          started: float = started) -> None:
            write_checkpoint(job.checkpoint, {
                "learner": job.name, "trainer": to_safe(trainer.state()), "metrics_bytes": log.size(),
                "train_wall_time_s": previous + time.perf_counter() - started, "spec": spec.model_dump(mode="json")})

        def on_replayed_step(row: dict[str, Any], job: TrainingJob = job, bars: list[Any] = bars) -> None:
            log.write({"type": "transition", "phase": "train", "learner": job.name, "replayed": True, **row})
            bars[0].update(1)

        main = job is jobs[0] and bool(spec.train.evaluate_at)
        trainer = Trainer(pipeline, spec.train, learner=job.learner, on_step=on_step, on_episode=on_episode,
                          on_checkpoint=on_checkpoint,
                          evaluate_budget=_budget_evaluator(resolved, pipeline, job, log, runner) if main else None,
                          demonstrations=replay, record=record, on_replayed_step=on_replayed_step,
                          on_recorded=on_recorded, stop=stop)
        if payload is not None:
            try:
                trainer.restore(from_safe(payload["trainer"]))
            except InputError as error:
                raise InputError(f"{job.checkpoint}: {error}") from None
        bar = _progress(spec.train.demonstrations + spec.train.autonomous, f"train {job.name}", "transition")
        bars.append(bar)
        bar.update(trainer.result.transitions)
        if payload is not None and not trainer.finished:
            print(f"resuming {job.name} at transition {trainer.result.transitions} (episode {trainer.episode}) "
                  f"from {job.checkpoint}", file=sys.stderr, flush=True)
        job.result = trainer.run()
        bar.close()
        job.wall_time_s = previous + time.perf_counter() - started


def _evaluate_settings(resolved: ResolvedSpec) -> EvaluateSpec:
    """The spec's evaluate section, or its defaults when it has none."""
    return resolved.spec.evaluate if resolved.spec.evaluate is not None else EvaluateSpec.model_validate({})


def _budget_evaluator(resolved: ResolvedSpec, pipeline: Pipeline, job: TrainingJob,
                      log: MetricsLog, runner: EpisodeRunner | None = None) -> Any:
    """The ``train.evaluate_at`` evaluation of ``job``'s learner: greedy, on the main protocol's scenarios.

    The main protocol is the first of ``evaluate.protocol``, whose evaluation is also the curve's last
    point (:func:`budget_curve`), so every point of the curve is measured on the same scenarios.
    """
    settings = _evaluate_settings(resolved)

    def evaluate_budget(trainer: Trainer) -> list[dict[str, Any]]:
        at = trainer.result.transitions
        scenarios = evaluation_scenarios(pipeline, settings, settings.protocol[0])
        bar = _progress(len(scenarios), f"evaluate {job.name} after {at} transitions", "episode")

        def on_step(phase: str, policy: str, scenario: Scenario, record: StepRecord) -> None:
            log.write({"type": "transition", "phase": "budget", "policy": policy, "after_transitions": at,
                       "scenario": scenario.name, "goal": scenario.goal.name, **record.to_json()})

        def on_episode(name: str, index: int, episode: EpisodeResult) -> None:
            log.write({"type": "episode", "phase": "budget", "policy": name, "after_transitions": at,
                       **episode.to_json()})
            bar.update(1)

        result = evaluate(pipeline, settings, policies={job.name: job.learner}, scenarios=scenarios,
                          on_step=on_step, on_episode=on_episode, runner=runner)[job.name]
        bar.close()
        return result.records

    return evaluate_budget


def budget_curve(training: TrainingResult, final: PolicyEvaluation | None,
                 milestones: Sequence[int], *, progress_name: str = "progress") -> list[dict[str, Any]]:
    """Success of the learner against its training budget: each ``evaluate_at`` evaluation, then the final one.

    Returns:
        One row per evaluation: ``points`` (the ``evaluate_at`` counts it stands for; the run's transitions
        for the final one), ``transitions``, ``planned``, ``final`` (the run's main evaluation) and the
        :meth:`PolicyEvaluation.summary` fields.
    """
    rows = []
    for entry in training.budget:
        result = PolicyEvaluation(policy="", records=entry["records"], milestones=milestones,
                                  progress_name=progress_name)
        rows.append({"points": [int(n) for n in entry["points"]], "transitions": int(entry["transitions"]),
                     "planned": int(entry["planned"]), "final": False,
                     **result.summary()})
    if final is not None:
        rows.append({"points": [training.transitions], "transitions": training.transitions,
                     "planned": training.planned, "final": True,
                     **final.summary()})
    return rows


EVALUATION_CHECKPOINT = Path("checkpoints") / "evaluation.json"
"""Where a run keeps the evaluation episodes done so far (plain JSON, written atomically)."""


def evaluation_checkpoint(protocol: str, index: int) -> Path:
    """The evaluation checkpoint of the ``index``-th protocol (the first keeps :data:`EVALUATION_CHECKPOINT`)."""
    return EVALUATION_CHECKPOINT if index == 0 else EVALUATION_CHECKPOINT.with_name(f"evaluation-{protocol}.json")


def _truncate(path: Path, size: int) -> None:
    with path.open("a+b") as handle:
        handle.truncate(size)


def run_pipeline(resolved: ResolvedSpec, run_dir: Path, *, resume: bool = False,
                 demonstrations: Path | None = None, workers: int = 1) -> dict[str, Any]:
    """Train and/or evaluate as the spec says, writing metrics, summary, report and figures to ``run_dir``.

    Training checkpoints to ``run_dir/checkpoints/training*.ckpt`` and evaluation records every
    finished episode in ``checkpoints/evaluation.json``; with ``resume`` the metrics log is cut back
    to the last checkpoint and the run continues from there with the same numbers. With
    ``demonstrations`` (a folder) the demonstration phase is replayed from the log recorded there
    for this spec, or recorded there when there is none (:mod:`.demonstrations`). With ``workers``
    > 1 the evaluation episodes (also those of ``train.evaluate_at``) run in that many worker
    processes (:mod:`.evaluation_pool`), with the same numbers.
    """
    from .checkpoints import CHECKPOINT_NAME
    from .evaluation_pool import EvaluationPool

    pool = EvaluationPool(resolved, workers) if workers != 1 else None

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
    protocols = list(spec.evaluate.protocol) if spec.evaluate is not None else []
    evaluation_states: dict[str, dict[str, Any] | None] = {protocol: None for protocol in protocols}
    if resume:  # cut the log back to the last checkpoint: what a killed run wrote after it is redone
        payloads = _read_training_checkpoints(jobs)
        evaluation_states = {protocol: _read_evaluation_checkpoint(run_dir / evaluation_checkpoint(protocol, index))
                             for index, protocol in enumerate(protocols)}
        written = [p for p in payloads if p is not None]
        latest = [state for state in evaluation_states.values() if state is not None]
        keep = (int(latest[-1]["metrics_bytes"]) if latest
                else int(written[-1]["metrics_bytes"]) if written else 0)
        _truncate(log_path, keep)
        if not written and not latest:
            print(f"{run_dir}: no checkpoint was written before it stopped: the run starts again from transition 0",
                  file=sys.stderr, flush=True)
    log = MetricsLog(log_path)
    stop = StopRequest()
    signals = stop_on_signals(stop)
    signals.__enter__()
    try:
        if jobs:
            stop.graceful = True
            try:
                _train_jobs(resolved, pipeline, jobs, payloads, log, demonstrations=demonstrations, stop=stop,
                            runner=pool)
            finally:
                stop.graceful = False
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
                                       title=f"{spec.name}: training of {main_name}",
                                       progress_key=pipeline.task.progress_metric,
                                       progress_label=pipeline.task.progress_label)
                figures.append(str(path.relative_to(run_dir)))
        if spec.evaluate is not None:
            by_protocol: dict[str, dict[str, Any]] = {}
            wall = 0.0
            for index, protocol in enumerate(protocols):
                results, episode_figures, seconds = _evaluate_with_checkpoints(
                    resolved, pipeline, {main_name: pipeline.policy, **baselines}, run_dir, log,
                    evaluation_states[protocol], protocol=protocol, index=index, runner=pool)
                if index == 0:
                    evaluations = results
                    figures += episode_figures
                by_protocol[protocol] = {name: result.summary() for name, result in results.items()}
                wall += seconds
            summary["evaluate"] = by_protocol[protocols[0]]
            summary["evaluate_protocol"] = protocols[0]
            if len(protocols) > 1:
                summary["evaluate_protocols"] = by_protocol
            summary["evaluate_wall_time_s"] = round(wall, 2)
            scenarios = evaluation_scenarios(pipeline, spec.evaluate, protocols[0])
            summary.update(pipeline.task.evaluation_extras(
                scenarios=scenarios, reset=lambda scenario: pipeline.reset(scenario)[2], seed=pipeline.seed))
            figures += write_success_figure(run_dir, evaluations, task=pipeline.task,
                                            max_steps=spec.evaluate.max_steps, summary=summary)
            summary["success_curves"] = {name: success_rates(result, spec.evaluate.max_steps)
                                         for name, result in evaluations.items()}
        if training is not None and training.budget:
            from .figures import training_budget_curve

            curve = budget_curve(training, evaluations.get(main_name), _evaluate_settings(resolved).milestones,
                                 progress_name=pipeline.task.progress_metric)
            summary["train"]["budget_curve"] = [{k: v for k, v in row.items() if k != "policy"} for row in curve]
            milestones = [int(m) for m in _evaluate_settings(resolved).milestones]
            path = training_budget_curve(
                curve, run_dir / "figures" / "budget_curve.png",
                title=f"{spec.name}: {main_name} against its training budget",
                references={f"{ref.short} <{m}": (ref.budget, rate) for ref in pipeline.task.published_results()
                            if ref.budget is not None for m, rate in ref.success_within.items() if m in milestones})
            figures.append(str(path.relative_to(run_dir)))
        summary["figures"] = figures
    except BaseException:
        if pool is not None:  # an interrupted or failed run: the workers' unfinished episodes are not waited for
            pool.terminate()
        raise
    finally:
        signals.__exit__(None, None, None)
        log.close()
        pipeline.close()
        if pool is not None:
            pool.close()
    summary["wall_time_s"] = round(time.perf_counter() - started, 2)
    lines = headline(evaluations)
    if len(summary.get("evaluate_protocols", {})) > 1:  # say which protocol the first lines are
        first = summary["evaluate_protocol"]
        lines = [line.replace(": ", f" [{first}]: ", 1) for line in lines]
    summary["headline"] = lines + protocol_headline(summary)
    atomic_write_text(run_dir / "summary.json", json.dumps(summary, indent=2, default=_json_default) + "\n")
    atomic_write_text(run_dir / "report.md", report_markdown(resolved, summary, training, evaluations,
                                                             task=pipeline.task))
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
                               run_dir: Path, log: MetricsLog, state: dict[str, Any] | None, *,
                               protocol: str = "held_out", index: int = 0, runner: EpisodeRunner | None = None,
                               ) -> tuple[dict[str, PolicyEvaluation], list[str], float]:
    """Evaluate ``policies`` (the first is the main one) on ``protocol``'s scenarios, checkpointing every episode.

    Every finished episode is recorded for resumption (by scenario index: with a ``runner`` episodes
    finish in any order); figures are drawn only for the first protocol (``index`` 0).

    Returns the evaluations, the per-episode figures (written as soon as an episode ends) and the
    evaluation wall time (including what a resumed run had spent before).
    """
    spec = resolved.spec
    assert spec.evaluate is not None
    main = next(iter(policies)) if index == 0 else None
    checkpoint = run_dir / evaluation_checkpoint(protocol, index)
    scenarios = evaluation_scenarios(pipeline, spec.evaluate, protocol)
    records: dict[str, list[dict[str, Any] | None]] = {name: [None] * len(scenarios) for name in policies}
    figures: list[str] = []
    previous = 0.0
    if state is not None:
        for name, earlier in state["records"].items():
            if name in policies:
                kept = list(earlier)[: len(scenarios)]
                records[name][: len(kept)] = kept
        figures = list(state.get("figures", []))
        previous = float(state.get("wall_time_s", 0.0))
    done_count = sum(r is not None for rs in records.values() for r in rs)
    bar = _progress(len(scenarios) * len(policies), f"evaluate ({protocol})", "episode")
    bar.update(done_count)
    started = time.perf_counter()

    def on_step(phase: str, policy: str, scenario: Scenario, record: StepRecord) -> None:
        log.write({"type": "transition", "phase": phase, "protocol": protocol, "policy": policy,
                   "scenario": scenario.name, "goal": scenario.goal.name, **record.to_json()})

    def on_episode(name: str, position: int, episode: EpisodeResult) -> None:
        log.write({"type": "episode", "phase": "evaluate", "protocol": protocol, "policy": name,
                   **episode.to_json()})
        if episode.frames:
            figures.extend(str(path.relative_to(run_dir)) for path in pipeline.task.episode_figures(
                episode, directory=run_dir / "figures", policy=name))
        records[name][position] = episode.to_json()
        bar.update(1)
        atomic_write_text(checkpoint, json.dumps({
            "format": "manipipe.evaluation", "records": records, "figures": figures,
            "metrics_bytes": log.size(), "wall_time_s": previous + time.perf_counter() - started}))

    checkpoint.parent.mkdir(parents=True, exist_ok=True)
    evaluations = evaluate(pipeline, spec.evaluate, policies=policies, scenarios=scenarios, frames_for=main,
                           on_step=on_step, on_episode=on_episode, done=records, runner=runner)
    bar.close()
    return evaluations, figures, previous + time.perf_counter() - started


def _training_summary(job: TrainingJob) -> dict[str, Any]:
    assert job.result is not None
    return {"transitions": job.result.transitions, "episodes": len(job.result.episodes),
            "planned_transitions": job.result.planned, "wall_time_s": round(job.wall_time_s, 2),
            "transitions_per_s": round(job.result.transitions / max(job.wall_time_s, 1e-9), 3)}


