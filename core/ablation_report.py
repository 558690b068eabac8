"""An ablation's results: ``ablation.csv`` (a row per cell x seed), ``report.md`` and its figures.

Every number comes from the runs' summaries and evaluation logs (:func:`run_metrics`), named
``PROTOCOL.WHO.METRIC``: WHO is ``policy`` for the cell's main policy (whatever an axis made it) or
a baseline's name; METRIC is ``success_within_N`` per milestone, the task's ``mean_final_*``
progress, steps to success, the failure counts (``failures_CAUSE`` per cause) and each of the
task's declared per-step metrics averaged over the run's evaluation steps (``step_mean_NAME``).
The report has one table per protocol and metric (mean [min, max] over the seeds, per cell, the
main policy's best cell marked where it beats another), a bar chart with min-max error bars per
table and the cells' success-against-steps curves overlaid. Nothing wall-clock timed enters a
table, so the same runs give the same files.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .rundir import atomic_write_text

if TYPE_CHECKING:
    from .ablation import AblationPlan

LOWER_IS_BETTER = ("steps_to_success", "void_grasps", "perception_failures", "simulator_faults")
"""Metric names (suffixes) where fewer is better; the failure counts (``failures_CAUSE``) too."""

FAILURES = "failures_"
"""The prefix of a failure count by cause (``failures_grasp_failed``)."""

STEP_MEAN = "step_mean_"
"""The prefix of a task's per-step metric averaged over a run's evaluation steps (``step_mean_placed``)."""

RECORD_FIELDS = frozenset({
    "type", "phase", "protocol", "policy", "learner", "scenario", "goal", "replayed", "after_transitions",
    "step", "action", "cell", "reward", "void_grasp", "perception_failed", "fault", "terminated", "truncated",
    "grasp_px", "grasp_world", "release_px", "release_world", "release_rotation", "sim_time", "wall_time"})
"""The keys of a ``metrics.jsonl`` transition that the loop writes beside the task's declared metrics."""

TIMED_SUFFIXES = ("_time", "_time_s")
"""A task metric named so is wall-clock timed (a planner's ``planning_time``): it differs between two runs of
the same spec and seed, so it is left out of the tables (same spec + same seeds -> the same files)."""

MAIN = "policy"
"""The name a cell's main policy has in metric keys."""


def step_metric_means(metrics_file: Path, default_protocol: str = "evaluate") -> dict[str, dict[str, dict[str, float]]]:
    """The task's per-step metrics of a run's evaluation, each averaged over the steps that report it.

    Args:
        metrics_file: the run's ``metrics.jsonl``.
        default_protocol: the protocol of a transition that names none.

    Returns:
        ``{protocol: {policy: {metric: mean}}}`` over the ``phase: evaluate`` transitions (empty when the
        file is missing). A metric is any finite number a transition carries beyond the loop's own fields
        (:data:`RECORD_FIELDS`, ``learn_*``); wall-clock timed ones (:data:`TIMED_SUFFIXES`) are left out.
    """
    sums: dict[str, dict[str, dict[str, list[float]]]] = {}
    try:
        lines = metrics_file.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError):
        return {}
    for line in lines:
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            continue  # a line cut by a kill: the resumed run wrote it again
        if not isinstance(record, dict) or record.get("type") != "transition" or record.get("phase") != "evaluate":
            continue
        protocol = str(record.get("protocol") or default_protocol)
        policy = str(record.get("policy") or "")
        for name, value in record.items():
            if (name in RECORD_FIELDS or name.startswith("learn_") or name.endswith(TIMED_SUFFIXES)
                    or isinstance(value, bool) or not isinstance(value, (int, float))
                    or not math.isfinite(float(value))):
                continue
            sums.setdefault(protocol, {}).setdefault(policy, {}).setdefault(name, []).append(float(value))
    return {protocol: {policy: {name: math.fsum(values) / len(values) for name, values in metrics.items()}
                       for policy, metrics in policies.items()} for protocol, policies in sums.items()}


def run_metrics(summary: Mapping[str, Any], main_policy: str,
                step_means: Mapping[str, Mapping[str, Mapping[str, float]]] | None = None,
                ) -> tuple[dict[str, float | None], dict[str, list[float]]]:
    """One run's metrics (``PROTOCOL.WHO.METRIC`` -> number or None) and success-against-steps curves (WHO -> rates).

    Args:
        summary: the run's ``summary.json``.
        main_policy: the name of the run's main policy (its metrics go under ``policy``).
        step_means: the task's per-step metrics averaged per protocol and policy (:func:`step_metric_means`):
            ``step_mean_NAME``.
    """
    protocols = summary.get("evaluate_protocols")
    if not protocols and "evaluate" in summary:
        protocols = {summary.get("evaluate_protocol", "evaluate"): summary["evaluate"]}
    metrics: dict[str, float | None] = {}
    for protocol, policies in (protocols or {}).items():
        for name, result in policies.items():
            who = MAIN if name == main_policy else name
            for milestone, rate in result.get("success_within", {}).items():
                metrics[f"{protocol}.{who}.success_within_{milestone}"] = float(rate)
            for key, value in result.items():
                if key in ("scenarios", "success_within", "policy") or isinstance(value, (dict, list, str)):
                    continue
                metrics[f"{protocol}.{who}.{key}"] = None if value is None else float(value)
            for cause, count in sorted((result.get("failures") or {}).items()):
                metrics[f"{protocol}.{who}.{FAILURES}{cause}"] = float(count)
    for protocol, policies in (step_means or {}).items():
        for name, means in policies.items():
            who = MAIN if name == main_policy else name
            for metric, value in sorted(means.items()):
                metrics[f"{protocol}.{who}.{STEP_MEAN}{metric}"] = float(value)
    curves = {(MAIN if name == main_policy else name): [float(r) for r in rates]
              for name, rates in summary.get("success_curves", {}).items()}
    return metrics, curves


def lower_is_better(metric: str) -> bool:
    """Whether a smaller value of ``metric`` (a key's last part) is the better one."""
    return metric.endswith(LOWER_IS_BETTER) or metric.startswith(FAILURES)


def has_direction(metric: str) -> bool:
    """Whether a better value of ``metric`` is known (a task's per-step metric has none: it may be any quantity)."""
    return not metric.startswith(STEP_MEAN)


def complete_rows(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """``rows`` with a zero for each failure cause a finished run did not meet (where it reports that policy)."""
    causes = [key for key in _ordered_keys(rows) if _split(key)[2].startswith(FAILURES)]
    completed = []
    for row in rows:
        row = dict(row)
        if row["status"] == "ok":
            metrics = dict(row["metrics"])
            present = {".".join(_split(key)[:2]) for key in metrics}
            for key in causes:
                if key not in metrics and ".".join(_split(key)[:2]) in present:
                    metrics[key] = 0.0
            row["metrics"] = metrics
        completed.append(row)
    return completed


def _split(key: str) -> tuple[str, str, str]:
    protocol, who, metric = key.split(".", 2)
    return protocol, who, metric


def _ordered_keys(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Every metric key of ``rows``, by protocol and policy (as they first appear).

    Within each: the summary's metrics (as they appear), the failure counts and the per-step means (by name).
    """
    keys: dict[str, None] = {}
    for row in rows:
        keys.update(dict.fromkeys(row["metrics"]))
    groups = list(dict.fromkeys(".".join(_split(key)[:2]) for key in keys))

    def rank(key: str) -> tuple[int, int, str]:
        metric = _split(key)[2]
        kind = 2 if metric.startswith(STEP_MEAN) else 1 if metric.startswith(FAILURES) else 0
        return groups.index(".".join(_split(key)[:2])), kind, metric if kind else ""

    return sorted(keys, key=rank)  # stable: the summary's metrics keep their order


def _number(value: float) -> str:
    if float(value).is_integer() and abs(value) >= 10:
        return f"{value:.0f}"
    return f"{value:.3f}"


def mean_min_max(values: Sequence[float | None]) -> tuple[float, float, float, int] | None:
    """Mean, min, max and count of the finite values (None when there is none): a result over seeds."""
    finite = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not finite:
        return None
    return float(np.mean(finite)), min(finite), max(finite), len(finite)


def cell_values(plan: AblationPlan, rows: Sequence[Mapping[str, Any]], key: str) -> dict[int, list[float | None]]:
    """Cell index -> the finished runs' values of ``key``, in seed order."""
    values: dict[int, list[float | None]] = {cell.index: [] for cell in plan.cells}
    for row in rows:
        if row["status"] == "ok":
            values[int(row["cell"])].append(row["metrics"].get(key))
    return values


def write_csv(directory: Path, plan: AblationPlan, rows: Sequence[Mapping[str, Any]]) -> Path:
    """``ablation.csv``: one row per cell x seed with every metric."""
    rows = complete_rows(rows)
    keys = _ordered_keys(rows)
    axes = [axis.path for axis in plan.ablate.axes]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["cell", *axes, "seed", "status", "reason", "run_dir", *keys])
    for row in rows:
        metrics = row["metrics"]
        writer.writerow([row["cell"], *[row["labels"][a] for a in axes], row["seed"], row["status"],
                         row["reason"] or "", row["run_dir"],
                         *["" if metrics.get(k) is None else repr(float(metrics[k])) for k in keys]])
    path = directory / "ablation.csv"
    atomic_write_text(path, buffer.getvalue())
    return path


def _table(plan: AblationPlan, rows: Sequence[Mapping[str, Any]], protocol: str, metric: str,
           whos: Sequence[str]) -> list[str]:
    axes = [axis.path for axis in plan.ablate.axes]
    stats = {who: {cell: mean_min_max(values) for cell, values in
                   cell_values(plan, rows, f"{protocol}.{who}.{metric}").items()} for who in whos}
    main = stats.get(MAIN, {})
    means = {cell: s[0] for cell, s in main.items() if s is not None}
    best: set[int] = set()
    if len(set(means.values())) > 1 and has_direction(metric):  # a best only where it beats another cell
        target = min(means.values()) if lower_is_better(metric) else max(means.values())
        best = {cell for cell, mean in means.items() if mean == target}
    if not has_direction(metric):
        direction = "the task's per-step metric, mean over the run's evaluation steps; no best cell marked"
    else:
        direction = ("lower is better" if lower_is_better(metric) else "higher is better") + \
            "; **bold**: the main policy's best cell"
    lines = [f"### {protocol}: {metric}", "", f"Mean [min, max] over the seeds (n = finished runs); {direction}.", "",
             "| cell | " + " | ".join(f"`{a}`" for a in axes) + " | " + " | ".join(f"`{w}`" for w in whos) + " |",
             "|" + " --- |" * (1 + len(axes) + len(whos))]
    for cell in plan.cells:
        entries = []
        for who in whos:
            s = stats[who][cell.index]
            text = "-" if s is None else f"{_number(s[0])} [{_number(s[1])}, {_number(s[2])}] (n={s[3]})"
            if who == MAIN and cell.index in best:
                text = f"**{text}**"
            entries.append(text)
        lines.append(f"| {cell.index} | " + " | ".join(cell.labels[a] for a in axes) + " | "
                     + " | ".join(entries) + " |")
    return [*lines, ""]


def _wrapped(text: str, width: int) -> str:
    return "\n".join(textwrap.wrap(text, width=max(12, width), break_long_words=True)) or text


def _bar_chart(plan: AblationPlan, rows: Sequence[Mapping[str, Any]], protocol: str, metric: str,
               whos: Sequence[str], path: Path) -> Path | None:
    """A bar per cell and policy (the mean over seeds) with min-max error bars; None when no run has a value."""
    from .figures import pyplot, save_figure

    stats_by_who = {who: [mean_min_max(cell_values(plan, rows, f"{protocol}.{who}.{metric}")[c.index])
                          for c in plan.cells] for who in whos}
    if not any(s is not None for stats in stats_by_who.values() for s in stats):
        return None
    plt = pyplot()
    cells = plan.cells
    width_in = max(5.0, 0.9 * len(cells) * max(1, len(whos)) ** 0.5 + 2.0)
    fig, axis = plt.subplots(figsize=(width_in, 4.2))
    width = 0.8 / max(1, len(whos))
    positions = np.arange(len(cells), dtype=float)
    for offset, who in enumerate(whos):
        stats = stats_by_who[who]
        means = np.array([s[0] if s else np.nan for s in stats])
        low = np.array([s[0] - s[1] if s else 0.0 for s in stats])
        high = np.array([s[2] - s[0] if s else 0.0 for s in stats])
        axis.bar(positions + (offset - (len(whos) - 1) / 2) * width, means, width, yerr=[low, high], capsize=3,
                 label=who)
    axis.set_xticks(positions)
    label_width = max(8, int(10 * width_in / max(1, len(cells))))
    axis.set_xticklabels(["\n".join(textwrap.shorten(label, width=label_width, placeholder="...")
                                     for label in c.labels.values()) for c in cells], fontsize=8)
    axis.set_ylabel(metric if len(metric) <= 28 else "mean over the seeds", fontsize=8)
    characters = int(width_in * 72 / (9 * 0.72))  # what fits across the figure at 9 pt
    axis.set_title(_wrapped(f"{plan.base.spec.name}: {protocol} {metric} (mean, min-max over seeds)", characters),
                   fontsize=9)
    axis.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def _curves_figure(plan: AblationPlan, rows: Sequence[Mapping[str, Any]], path: Path) -> Path | None:
    from .figures import pyplot, save_figure

    curves: dict[int, list[list[float]]] = {cell.index: [] for cell in plan.cells}
    for row in rows:
        if row["status"] == "ok" and MAIN in row.get("curves", {}):
            curves[int(row["cell"])].append(row["curves"][MAIN])
    if not any(curves.values()):
        return None
    plt = pyplot()
    fig, axis = plt.subplots(figsize=(6.0, 3.8))
    for cell in plan.cells:
        runs = curves[cell.index]
        if not runs:
            continue
        length = min(len(r) for r in runs)
        stacked = np.array([r[:length] for r in runs]) * 100.0
        steps = np.arange(1, length + 1)
        line = axis.plot(steps, stacked.mean(axis=0), marker=".", label=cell.name)[0]
        if len(runs) > 1:
            axis.fill_between(steps, stacked.min(axis=0), stacked.max(axis=0), color=line.get_color(), alpha=0.15)
    axis.set_xlabel("step budget")
    axis.set_ylabel("solved (%)")
    axis.set_ylim(0, 100)
    axis.set_title(_wrapped(f"{plan.base.spec.name}: the main policy per cell (mean, min-max band over seeds)", 72),
                   fontsize=9)
    axis.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def write_results(directory: Path, plan: AblationPlan, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Write ``ablation.csv``, ``report.md`` and ``figures/``; returns the report's path."""
    rows = complete_rows(rows)
    write_csv(directory, plan, rows)
    keys = _ordered_keys(rows)
    groups: dict[tuple[str, str], list[str]] = {}
    for key in keys:
        protocol, who, metric = _split(key)
        whos = groups.setdefault((protocol, metric), [])
        if who not in whos:
            whos.append(who)
    for group, whos in groups.items():
        groups[group] = [w for w in whos if w == MAIN] + [w for w in whos if w != MAIN]
    spec = plan.base.spec
    failed = [row for row in rows if row["status"] != "ok"]
    finished = len(rows) - len(failed)
    lines = [f"# Ablation of `{spec.name}`", "",
             f"Spec `{plan.spec_file}`" + (f" with `-o {' -o '.join(plan.overrides)}`" if plan.overrides else "")
             + f"; mode `{plan.ablate.mode}`; {len(plan.cells)} cells x {len(plan.seeds)} seeds "
             f"({', '.join(map(str, plan.seeds))}) = {len(rows)} runs, {finished} finished.", "",
             "Axes: " + "; ".join(f"`{axis.path}`" for axis in plan.ablate.axes) + ". Every run's directory is under "
             "`runs/`; `ablation.csv` has a row per cell x seed.", ""]
    pending = [row for row in failed if row["status"] == "pending"]
    failed = [row for row in failed if row["status"] != "pending"]
    if failed:
        lines += ["## Failed runs", "", "| cell | seed | reason |", "| --- | --- | --- |"]
        lines += [f"| {row['cell_name']} | {row['seed']} | {row['reason']} |" for row in failed]
        lines.append("")
    if pending:
        lines += ["## Not run yet", "", "The sweep was stopped before these runs (`--resume` runs them): "
                  + "; ".join(f"{row['cell_name']} seed {row['seed']}" for row in pending) + ".", ""]
    figures_dir = directory / "figures"
    lines += ["## Results", ""]
    for (protocol, metric), whos in groups.items():
        lines += _table(plan, rows, protocol, metric, whos)
        name = re.sub(r"[^A-Za-z0-9._-]+", "-", f"{protocol}_{metric}") + ".png"
        if _bar_chart(plan, rows, protocol, metric, whos, figures_dir / name) is not None:
            lines += [f"![{protocol} {metric}](figures/{name})", ""]
    curves = _curves_figure(plan, rows, figures_dir / "success_curves.png")
    if curves is not None:
        lines += ["## Success against the step budget", "", "![success curves](figures/success_curves.png)", ""]
    path = directory / "report.md"
    atomic_write_text(path, "\n".join(lines))
    return path
