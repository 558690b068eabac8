"""Figures every run can draw, whatever its task: training curves and success-rate curves (PNG).

Tasks draw their own per-episode figures (:meth:`~manipipe.core.interfaces.task.Task.episode_figures`)
with the helpers here (:func:`pyplot`, :func:`save_figure`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np


def moving_average(values: Sequence[float], window: int) -> np.ndarray:
    """The trailing moving average of ``values`` (the first entries average over what is there so far).

    Args:
        values: The series.
        window: The number of entries averaged (at least 1).

    Returns:
        An array as long as ``values``.

    Raises:
        ValueError: When ``window`` is below 1.
    """
    if window < 1:
        raise ValueError(f"moving_average: window must be >= 1, got {window}")
    data = np.asarray(values, dtype=float)
    if data.size == 0:
        return data
    cumulative = np.concatenate([[0.0], np.cumsum(data)])
    ends = np.arange(1, data.size + 1)
    starts = np.maximum(0, ends - window)
    return np.asarray((cumulative[ends] - cumulative[starts]) / (ends - starts), dtype=float)


def pyplot() -> Any:
    """Matplotlib's pyplot on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: Path, dpi: int) -> Path:
    """Write ``fig`` to ``path`` (parent folders created) and close it."""
    plt = pyplot()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def finite_range(values: np.ndarray) -> tuple[float, float]:
    """The min and max of the finite values (0, 0 when there are none)."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return 0.0, 0.0
    return float(finite.min()), float(finite.max())


def _number(value: Any) -> float | None:
    if value is None or isinstance(value, bool | str):
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def _series(metrics: Sequence[Mapping[str, Any]], xs: np.ndarray, key: str) -> tuple[np.ndarray, np.ndarray]:
    pairs = [(x, v) for x, m in zip(xs, metrics, strict=True) if (v := _number(m.get(key))) is not None]
    if not pairs:
        return np.zeros(0), np.zeros(0)
    both = np.asarray(pairs, dtype=float)
    return both[:, 0], both[:, 1]


def demonstration_spans(transitions: Sequence[float], phases: Sequence[Any]) -> list[tuple[float, float]]:
    """The (start, end) transition ranges of consecutive ``"demonstration"`` entries, half a transition wide each side.

    Args:
        transitions: The transitions' indices, in order.
        phases: Their phases, as long as ``transitions``.

    Returns:
        One (start, end) pair per run of demonstration transitions.
    """
    spans: list[tuple[float, float]] = []
    start: float | None = None
    last = 0.0
    for x, phase in zip(transitions, phases, strict=True):
        if phase == "demonstration":
            if start is None:
                start = float(x)
            last = float(x)
        elif start is not None:
            spans.append((start - 0.5, last + 0.5))
            start = None
    if start is not None:
        spans.append((start - 0.5, last + 0.5))
    return spans


def _no_data(axis: Any, what: str) -> None:
    axis.text(0.5, 0.5, f"no {what} recorded", ha="center", va="center", fontsize=8, transform=axis.transAxes)


def _training_curves_figure(metrics: Sequence[Mapping[str, Any]], title: str, progress_key: str,
                            progress_label: str) -> Any:
    if not metrics:
        raise ValueError("training_curves: metrics is empty, there is no training transition to plot")
    plt = pyplot()
    xs = np.asarray([_number(m.get("transition")) if _number(m.get("transition")) is not None else float(i)
                     for i, m in enumerate(metrics)], dtype=float)
    spans = demonstration_spans(xs.tolist(), [m.get("phase") for m in metrics])
    fig, axes = plt.subplots(4, 1, figsize=(7.0, 8.0), sharex=True)
    reward_axis, loss_axis, progress_axis, epsilon_axis = axes

    x, reward = _series(metrics, xs, "reward")
    if reward.size:
        reward_axis.scatter(x, reward, s=6, alpha=0.5, color="tab:blue", label="reward")
        window = max(1, min(25, reward.size // 10))
        reward_axis.plot(x, moving_average(reward.tolist(), window), color="tab:red", linewidth=1.4,
                         label=f"moving average ({window})")
    else:
        _no_data(reward_axis, "reward")
    reward_axis.set_ylabel("reward")

    drawn = []
    for key, colour in (("loss", "tab:purple"), ("td_error", "tab:orange")):
        x, values = _series(metrics, xs, key)
        values = np.abs(values) if key == "td_error" else values
        if values.size:
            loss_axis.plot(x, values, color=colour, linewidth=0.9, label=key.replace("_", " "))
            drawn.append(values)
    if drawn:
        if all(bool(np.all(values > 0)) for values in drawn):
            loss_axis.set_yscale("log")
    else:
        _no_data(loss_axis, "loss")
    loss_axis.set_ylabel("loss")

    x, progress = _series(metrics, xs, progress_key)
    if progress.size:
        progress_axis.plot(x, progress, marker=".", markersize=3, linewidth=0.6, color="tab:green",
                           label=progress_label)
    x, threshold = _series(metrics, xs, "threshold")
    if threshold.size:
        progress_axis.step(x, threshold, where="post", color="black", linewidth=1.2, label="curriculum threshold")
    if not progress.size and not threshold.size:
        _no_data(progress_axis, progress_label)
    progress_axis.set_ylabel(progress_label)
    progress_axis.set_ylim(-0.02, 1.02)

    x, epsilon = _series(metrics, xs, "epsilon")
    if epsilon.size:
        epsilon_axis.plot(x, epsilon, color="tab:brown", linewidth=1.2, label="\u03b5")
        epsilon_axis.set_ylim(-0.02, max(1.02, float(epsilon.max()) + 0.02))
    else:
        _no_data(epsilon_axis, "epsilon")
    epsilon_axis.set_ylabel("\u03b5 (exploration)")
    x, q_mean = _series(metrics, xs, "q_mean")
    if q_mean.size:
        q_axis = epsilon_axis.twinx()
        q_axis.plot(x, q_mean, color="tab:cyan", linewidth=0.9, label="mean Q")
        q_axis.set_ylabel("mean Q", color="tab:cyan", fontsize=8)
    epsilon_axis.set_xlabel("transition")

    for axis in axes:
        for k, (start, end) in enumerate(spans):
            axis.axvspan(start, end, color="0.85", alpha=0.6, zorder=0, label="demonstration" if k == 0 else None)
        axis.grid(alpha=0.3)
        handles, _ = axis.get_legend_handles_labels()
        if handles:
            axis.legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def training_curves(metrics: Sequence[Mapping[str, Any]], path: Path, *, title: str = "",
                    progress_key: str = "progress", progress_label: str = "") -> Path:
    """Write the training curves: reward, loss, the task's progress with the curriculum threshold, and epsilon.

    One dict per training transition with keys ``transition`` (int), ``phase`` (``"demonstration"`` or
    ``"autonomous"``), ``reward``, ``<progress_key>`` (the task's progress metric), ``threshold`` and optionally
    ``loss``, ``epsilon``, ``td_error`` (drawn as ``|td_error|`` with the loss) and ``q_mean`` (drawn on a
    right-hand axis of the epsilon panel). Missing, None or non-finite values are skipped. Panels: reward (points
    and a trailing moving average); loss (log scale when every value is positive); the progress with the
    curriculum threshold as a step line; epsilon. The demonstration phase is shaded grey in every panel.

    Args:
        metrics: The per-transition metrics, in training order.
        path: The PNG to write (parent folders are created).
        title: The figure's title (none when empty).
        progress_key: The metrics key of the task's progress.
        progress_label: Its axis label (the key when empty).

    Returns:
        ``path``.

    Raises:
        ValueError: When ``metrics`` is empty.
    """
    return save_figure(_training_curves_figure(metrics, title, progress_key, progress_label or progress_key), path,
                       dpi=100)


def _solved_axes(axis: Any, references: Mapping[str, tuple[float, float]] | None, *, xlabel: str) -> None:
    """Stars at the published results, the labels, a 0-100 % scale, grid and legend of a success plot."""
    for label, (x, rate) in (references or {}).items():
        axis.scatter([x], [rate * 100.0], marker="*", s=90, color="black", zorder=5)
        axis.annotate(label, (x, rate * 100.0), textcoords="offset points", xytext=(4, -10), fontsize=7)
    axis.set_xlabel(xlabel)
    axis.set_ylabel("scenarios solved (%)")
    axis.set_ylim(-2, 102)
    axis.grid(alpha=0.3)
    axis.legend(fontsize=7)


def success_curve(curves: Mapping[str, Sequence[float]], path: Path, *, references: Mapping[str, tuple[int, float]]
                  | None = None, ceiling: float | None = None, ceiling_label: str | None = None) -> Path:
    """Write success rate versus step budget, one line per policy (``curves[name][k-1]`` = rate within k steps).

    ``ceiling`` (a fraction) draws the best any policy can reach as a dashed line, labelled ``ceiling_label``.
    """
    plt = pyplot()
    fig, axis = plt.subplots(figsize=(5.5, 3.6))
    if ceiling is not None:
        axis.axhline(ceiling * 100.0, color="grey", linestyle="--", linewidth=1.0,
                     label=ceiling_label or "ceiling")
    for name, rates in curves.items():
        axis.plot(np.arange(1, len(rates) + 1), np.asarray(rates) * 100.0, marker=".", label=name)
    _solved_axes(axis, references, xlabel="step budget")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def training_budget_curve(rows: Sequence[Mapping[str, Any]], path: Path, *, title: str = "",
                          references: Mapping[str, tuple[float, float]] | None = None) -> Path:
    """Write success within each milestone against training transitions (rows of :func:`runner.budget_curve`).

    Each row needs ``transitions`` and ``success_within`` (milestone -> fraction); ``references`` maps a
    label to a (transitions, fraction) point drawn as a star (a published result).
    """
    plt = pyplot()
    fig, axis = plt.subplots(figsize=(5.5, 3.6))
    xs = np.asarray([float(row["transitions"]) for row in rows])
    milestones = list(rows[0]["success_within"]) if rows else []
    for milestone in milestones:
        rates = np.asarray([float(row["success_within"][milestone]) for row in rows]) * 100.0
        axis.plot(xs, rates, marker="o", label=f"within {milestone} steps")
    _solved_axes(axis, references, xlabel="training transitions")
    if title:
        axis.set_title(title, fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
