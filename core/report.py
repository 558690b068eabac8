"""A run's report: the skeleton every task shares, with the task's own sections and published results.

The skeleton is set-up (spec, overrides, components), training (protocol, curves, the budget
table), evaluation (success within each milestone per policy, mean steps, final progress,
failures), the per-scenario table and the figures. The task adds what only it knows
(:meth:`~manipipe.core.interfaces.task.Task.published_results`,
:meth:`~manipipe.core.interfaces.task.Task.report_notes`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .interfaces import Task
from .protocols import PolicyEvaluation, TrainingResult
from .spec import ResolvedSpec

__all__ = ["budget_lines", "headline", "report_markdown", "scenario_table", "success_rates", "write_success_figure"]


def success_rates(result: PolicyEvaluation, max_steps: int) -> list[float]:
    """Fraction solved within k steps, for k = 1 .. max_steps."""
    return [result.success_within(k) for k in range(1, max_steps + 1)]


def write_success_figure(run_dir: Path, evaluations: dict[str, PolicyEvaluation], *, task: Task, max_steps: int,
                         summary: Mapping[str, Any]) -> list[str]:
    """The success-rate-versus-step-budget curve of every policy beside the task's published results; its path."""
    from .figures import success_curve

    curves = {name: success_rates(result, max_steps) for name, result in evaluations.items()}
    references = {f"{ref.short} <{k}": (k, rate) for ref in task.published_results()
                  for k, rate in ref.success_within.items() if k <= max_steps}
    ceiling = task.success_ceiling(summary)
    path = success_curve(curves, run_dir / "figures" / "success_rate.png", references=references,
                         ceiling=None if ceiling is None else ceiling[0],
                         ceiling_label=None if ceiling is None else ceiling[1])
    return [str(path.relative_to(run_dir))]


def scenario_table(evaluations: dict[str, PolicyEvaluation]) -> list[str]:
    """Markdown lines: per scenario and goal, each policy's steps to success (or its final progress)."""
    names = list(evaluations)
    first = evaluations[names[0]].records if names else []
    if not first:
        return []
    progress = evaluations[names[0]].progress_name
    lines = ["### Per scenario", "", f"Steps to success, or `-` with the final {progress} when not solved.", "",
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
            cells.append(str(r["steps_to_success"]) if r["success"] else f"- ({r[f'final_{progress}']:.2f})")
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


def budget_lines(curve: Sequence[dict[str, Any]], figures: Sequence[str], *, progress: str) -> list[str]:
    """The report's "success against training budget" table (``train.evaluate_at``), or nothing."""
    if not curve:
        return []
    milestones = list(curve[0]["success_within"])
    header = ["training transitions", "of them planned", *[f"within {m} steps" for m in milestones],
              f"final {progress}", "void grasps"]
    lines = ["### Success against training budget", "",
             "The learner evaluated greedily on the main protocol's scenarios during training (`train.evaluate_at`, "
             "at the first episode boundary at or after each count) and at the end (the evaluation below). "
             "Acted transitions; the planned ones (`train.learn_from_plans`) are counted apart.", "",
             "| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for row in curve:
        rates = [f"{row['success_within'][m]:.1%}" for m in milestones]
        label = f"{row['transitions']}" + (" (end)" if row["final"] else "")
        value = row[f"mean_final_{progress}"]
        final = "-" if value is None else f"{value:.3f}"
        lines.append(f"| {label} | {row['planned']} | " + " | ".join(rates) + f" | {final} | {row['void_grasps']} |")
    lines.append("")
    if "figures/budget_curve.png" in figures:
        lines += ["![success against training budget](figures/budget_curve.png)", ""]
    return lines


def _training_lines(resolved: ResolvedSpec, summary: dict[str, Any], *, progress: str) -> list[str]:
    spec = resolved.spec
    t = summary["train"]
    tr = spec.train
    assert tr is not None
    phases = (f"{tr.demonstrations} demonstrations by `{tr.demonstrator}` then {tr.autonomous} autonomous "
              f"transitions, {tr.updates_per_transition} gradient update(s) per transition; targets change every "
              f"{tr.change_target_every} transitions or when {progress} reaches the threshold "
              f"({tr.threshold_start} rising by {tr.threshold_step} every {tr.threshold_every} "
              f"to {tr.threshold_end})")
    lines = ["## Training", "",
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
    lines += budget_lines(t.get("budget_curve", []), summary.get("figures", []), progress=progress)
    return lines


PROTOCOL_WORDS = {"held_out": "held-out scenarios (goals placed from their own stream, never trained on)",
                  "paper": "scenarios on the training goals as trained on, from new initial configurations"}
"""How the report describes each evaluation protocol (``evaluate.protocol``)."""


def protocol_headline(summary: dict[str, Any]) -> list[str]:
    """One line per policy for each evaluation protocol after the first (the first is :func:`headline`'s)."""
    lines = []
    for protocol, results in list(summary.get("evaluate_protocols", {}).items())[1:]:
        for name, result in results.items():
            rates = ", ".join(f"{rate:.1%} within {m}" for m, rate in result["success_within"].items())
            lines.append(f"{name} [{protocol}]: {rates} steps ({result['scenarios']} scenarios)")
    return lines


def _protocol_lines(summary: dict[str, Any], milestones: Sequence[int], *, progress: str) -> list[str]:
    """A table per evaluation protocol after the first."""
    lines: list[str] = []
    for protocol, results in list(summary.get("evaluate_protocols", {}).items())[1:]:
        lines += [f"### Protocol `{protocol}`", "", f"The same policies on {PROTOCOL_WORDS.get(protocol, protocol)}.",
                  ""]
        header = ["policy", *[f"within {m} steps" for m in milestones], f"final {progress}", "failures"]
        lines += ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
        for name, result in results.items():
            n = result["scenarios"]
            rates = [f"{result['success_within'][str(m)]:.1%} ({round(result['success_within'][str(m)] * n)}/{n})"
                     for m in milestones]
            final = result.get(f"mean_final_{progress}")
            failures = ", ".join(f"{k}: {v}" for k, v in sorted(result["failures"].items())) or "none"
            lines.append(f"| `{name}` | " + " | ".join(rates) + f" | {'-' if final is None else f'{final:.3f}'} | "
                         f"{failures} |")
        lines.append("")
    return lines


def _evaluation_lines(resolved: ResolvedSpec, summary: dict[str, Any], evaluations: dict[str, PolicyEvaluation],
                      *, task: Task) -> list[str]:
    spec = resolved.spec
    ev = spec.evaluate
    assert ev is not None
    progress = task.progress_metric
    first = ev.protocol[0]
    lines = ["## Evaluation", "",
             f"Protocol `{first}`: {ev.scenarios} {PROTOCOL_WORDS.get(first, first)} (seed {ev.seed}), at most "
             f"{ev.max_steps} steps, success when {task.success_description}.", ""]
    header = ["policy", *[f"within {m} steps" for m in ev.milestones], "mean steps (solved)", f"final {progress}",
              "failures", "void grasps", "perception failures"]
    lines += ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for name, result in evaluations.items():
        s = result.summary()
        failures = ", ".join(f"{k}: {v}" for k, v in sorted(s["failures"].items())) or "none"
        mean_steps = "-" if s["mean_steps_to_success"] is None else f"{s['mean_steps_to_success']:.1f}"
        rates = [f"{result.success_within(m):.1%} ({round(result.success_within(m) * len(result.records))}/"
                 f"{len(result.records)})" for m in ev.milestones]
        lines.append(f"| `{name}` | " + " | ".join(rates) + f" | {mean_steps} | {s[f'mean_final_{progress}']:.3f} | "
                     f"{failures} | {s['void_grasps']} | {s['perception_failures']} |")
    published = task.published_results()
    for ref in published:
        rates = [f"{ref.success_within[m]:.1%}" if m in ref.success_within else "-" for m in ev.milestones]
        lines.append(f"| {ref.label} | " + " | ".join(rates) + f" | - | - | {ref.failures} | - | - |")
    lines.append("")
    if spec.policy is not None and spec.policy.plugin in evaluations:
        main = evaluations[spec.policy.plugin]
        ours = ", ".join(f"{main.success_within(m):.1%} within {m}" for m in ev.milestones)
        trained = (f" after {summary['train']['transitions']} training transitions "
                   f"(training wall time {summary['train']['wall_time_s']} s)") if "train" in summary else ""
        for ref in published:
            gaps = ", ".join(f"{(main.success_within(m) - ref.success_within[m]) * 100:+.1f} points within {m}"
                             for m in ev.milestones if m in ref.success_within)
            lines += [f"{ref.summary}. Ours, `{spec.policy.plugin}`{trained}: {ours}"
                      + (f" ({gaps} against {ref.short})." if gaps else "."), ""]
    lines += _protocol_lines(summary, ev.milestones, progress=progress)
    lines += task.report_notes(summary)
    lines += scenario_table(evaluations)
    lines += ["## Figures", ""]
    lines += [f"![{Path(f).stem}]({f})" for f in summary.get("figures", [])
              if "training_curves" not in f and "budget_curve" not in f]
    lines.append("")
    return lines


def report_markdown(resolved: ResolvedSpec, summary: dict[str, Any], training: TrainingResult | None,
                    evaluations: dict[str, PolicyEvaluation], *, task: Task) -> str:
    """The run's report: set-up, training, evaluation tables beside the task's published results, figures."""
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
        lines += _training_lines(resolved, summary, progress=task.progress_metric)
    if evaluations:
        lines += _evaluation_lines(resolved, summary, evaluations, task=task)
    return "\n".join(lines)
