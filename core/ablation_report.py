"""An ablation's results: ``ablation.csv`` (a row per cell x seed), ``report.md`` and its figures.

Every number comes from the runs' summaries (:func:`run_metrics`), named
``PROTOCOL.WHO.METRIC``: WHO is ``policy`` for the cell's main policy (whatever an axis made it) or
a baseline's name; METRIC is ``success_within_N`` per milestone, the task's ``mean_final_*``
progress, steps to success and the failure counts. The report has one table per protocol and
metric (mean [min, max] over the seeds, per cell, the best cell of the main policy marked), a bar
chart with min-max error bars per metric and the cells' success-against-steps curves overlaid.
Nothing timed enters a table, so the same runs give the same files.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .rundir import atomic_write_text

if TYPE_CHECKING:
    from .ablation import AblationPlan

LOWER_IS_BETTER = ("steps_to_success", "void_grasps", "perception_failures", "simulator_faults")
"""Metric names (suffixes) where fewer is better; every other metric is better higher."""

MAIN = "policy"
"""The name a cell's main policy has in metric keys."""


def run_metrics(summary: Mapping[str, Any], main_policy: str) -> tuple[dict[str, float | None], dict[str, list[float]]]:
    """One run's metrics (``PROTOCOL.WHO.METRIC`` -> number or None) and success-against-steps curves (WHO -> rates).

    Args:
        summary: the run's ``summary.json``.
        main_policy: the name of the run's main policy (its metrics go under ``policy``).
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
    curves = {(MAIN if name == main_policy else name): [float(r) for r in rates]
              for name, rates in summary.get("success_curves", {}).items()}
    return metrics, curves


def lower_is_better(metric: str) -> bool:
    """Whether a smaller value of ``metric`` (a key's last part) is the better one."""
    return metric.endswith(LOWER_IS_BETTER)


def _split(key: str) -> tuple[str, str, str]:
    protocol, who, metric = key.split(".", 2)
    return protocol, who, metric


def _ordered_keys(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    keys: dict[str, None] = {}
    for row in rows:
        keys.update(dict.fromkeys(row["metrics"]))
    return list(keys)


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
    if len(means) > 1:
        target = min(means.values()) if lower_is_better(metric) else max(means.values())
        best = {cell for cell, mean in means.items() if mean == target}
    direction = "lower is better" if lower_is_better(metric) else "higher is better"
    lines = [f"### {protocol}: {metric}", "", f"Mean [min, max] over the seeds (n = finished runs); {direction}; "
             "**bold**: the main policy's best cell.", "",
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


def _bar_chart(plan: AblationPlan, rows: Sequence[Mapping[str, Any]], protocol: str, metric: str,
               whos: Sequence[str], path: Path) -> Path:
    from .figures import pyplot, save_figure

    plt = pyplot()
    cells = plan.cells
    fig, axis = plt.subplots(figsize=(max(5.0, 0.9 * len(cells) * max(1, len(whos)) ** 0.5 + 2.0), 3.8))
    width = 0.8 / max(1, len(whos))
    positions = np.arange(len(cells), dtype=float)
    for offset, who in enumerate(whos):
        values = cell_values(plan, rows, f"{protocol}.{who}.{metric}")
        stats = [mean_min_max(values[c.index]) for c in cells]
        means = np.array([s[0] if s else np.nan for s in stats])
        low = np.array([s[0] - s[1] if s else 0.0 for s in stats])
        high = np.array([s[2] - s[0] if s else 0.0 for s in stats])
        axis.bar(positions + (offset - (len(whos) - 1) / 2) * width, means, width, yerr=[low, high], capsize=3,
                 label=who)
    axis.set_xticks(positions)
    axis.set_xticklabels(["\n".join(c.labels.values()) for c in cells], fontsize=8)
    axis.set_ylabel(metric)
    axis.set_title(f"{plan.base.spec.name}: {protocol} {metric} (min-max over seeds)", fontsize=9)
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
    axis.set_title(f"{plan.base.spec.name}: the main policy per cell (mean, min-max band over seeds)", fontsize=9)
    axis.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def write_results(directory: Path, plan: AblationPlan, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Write ``ablation.csv``, ``report.md`` and ``figures/``; returns the report's path."""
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
        if metric.startswith("success_within_") or metric.startswith("mean_final_"):
            name = f"{protocol}_{metric}.png"
            _bar_chart(plan, rows, protocol, metric, whos, figures_dir / name)
            lines += [f"![{protocol} {metric}](figures/{name})", ""]
    curves = _curves_figure(plan, rows, figures_dir / "success_curves.png")
    if curves is not None:
        lines += ["## Success against the step budget", "", "![success curves](figures/success_curves.png)", ""]
    path = directory / "report.md"
    atomic_write_text(path, "\n".join(lines))
    return path
