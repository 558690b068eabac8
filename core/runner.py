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
from pathlib import Path
from typing import IO, Any

from .errors import InputError
from .pipeline import Pipeline, StepRecord
from .protocols import PolicyEvaluation, TrainingResult, evaluate, evaluation_scenarios, train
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


def run_spec(spec_path: Path, *, overrides: Sequence[str], out: Path, block: Sequence[str]) -> int:
    """Run the spec at ``spec_path``; returns the process exit code.

    Raises:
        SpecError: the spec or an override is invalid (exit code 2).
        InputError: the spec lacks what a run needs.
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
    run_dir = create_run_dir(resolved, parent=out)
    print(f"run directory: {run_dir}", flush=True)
    summary = run_pipeline(resolved, run_dir)
    print(f"report: {run_dir / 'report.md'}")
    for line in summary.get("headline", []):
        print(line)
    return 0


def run_pipeline(resolved: ResolvedSpec, run_dir: Path) -> dict[str, Any]:
    """Train and/or evaluate as the spec says, writing metrics, summary, report and figures to ``run_dir``."""
    spec = resolved.spec
    started = time.perf_counter()
    pipeline = Pipeline(resolved)
    log = MetricsLog(run_dir / "metrics.jsonl")
    summary: dict[str, Any] = {"name": spec.name, "seed": spec.seed, "run_dir": str(run_dir)}
    training: TrainingResult | None = None
    evaluations: dict[str, PolicyEvaluation] = {}
    try:
        if spec.train is not None:
            total = spec.train.demonstrations + spec.train.autonomous
            bar = _progress(total, "train", "transition")

            def on_train(phase: str, policy: str, scenario: Scenario, record: StepRecord) -> None:
                log.write({"type": "transition", "phase": phase, "scenario": scenario.name,
                           "goal": scenario.goal.name, **record.to_json()})
                bar.update(1)

            t0 = time.perf_counter()
            training = train(pipeline, spec.train, on_step=on_train)
            bar.close()
            for episode in training.episodes:
                log.write({"type": "episode", "phase": "train", **episode.to_json()})
            summary["train"] = {"transitions": training.transitions, "episodes": len(training.episodes),
                                "wall_time_s": round(time.perf_counter() - t0, 2)}
            if pipeline.policy.learns:
                checkpoint = pipeline.policy.save(run_dir / "policy.ckpt")
                summary["train"]["checkpoint"] = checkpoint.name
        if spec.evaluate is not None:
            policies = {spec.policy.plugin if spec.policy else "policy": pipeline.policy}
            for name in spec.evaluate.baselines:
                if name not in policies:
                    policies[name] = pipeline.build_policy(name)
            main = next(iter(policies))
            scenarios = evaluation_scenarios(pipeline, spec.evaluate)
            bar = _progress(len(scenarios) * len(policies), "evaluate", "episode")

            def on_eval(phase: str, policy: str, scenario: Scenario, record: StepRecord) -> None:
                log.write({"type": "transition", "phase": phase, "scenario": scenario.name,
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
            summary["figures"] = write_figures(run_dir, evaluations, main=main, max_steps=spec.evaluate.max_steps)
    finally:
        log.close()
        pipeline.close()
    summary["wall_time_s"] = round(time.perf_counter() - started, 2)
    summary["headline"] = headline(evaluations)
    atomic_write_text(run_dir / "summary.json", json.dumps(summary, indent=2, default=_json_default) + "\n")
    atomic_write_text(run_dir / "report.md", report_markdown(resolved, summary, training, evaluations))
    return summary


def success_rates(result: PolicyEvaluation, max_steps: int) -> list[float]:
    """Fraction solved within k steps, for k = 1 .. max_steps."""
    return [result.success_within(k) for k in range(1, max_steps + 1)]


def write_figures(run_dir: Path, evaluations: dict[str, PolicyEvaluation], *, main: str, max_steps: int,
                  ) -> list[str]:
    """Montages of the main policy's first episodes and the success-rate curve; returns their paths."""
    from .figures import episode_montage, success_curve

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
        lines += ["## Training", "",
                  f"{t['transitions']} transitions in {t['episodes']} episodes, {t['wall_time_s']} s.", ""]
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
        lines += ["## Figures", ""]
        lines += [f"![{Path(f).stem}]({f})" for f in summary.get("figures", [])]
        lines.append("")
    return "\n".join(lines)
