"""Figures of a run: per-episode montages (paper Figs. 4, 7-8 style), training curves and success-rate curves (PNG).

State cells are drawn like the paper's figures: black background (0), dark grey target only (1),
white current only (2), light grey overlap (3). On camera images the grasp point is a red circle
and the release point a green one; on Q-value maps the chosen grasp cell is a red star.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .pipeline import Frame

STATE_COLOURS = np.array([[0, 0, 0], [90, 90, 90], [255, 255, 255], [190, 190, 190]], dtype=np.uint8)
"""RGB of state values 0 (background), 1 (target only), 2 (current only), 3 (overlap)."""

Q_COLOURMAP = "viridis"
"""Matplotlib colour map of the Q-value heat maps (one colour scale per panel)."""

SUCCESS_RHO = 0.9
"""The paper's success overlap score: a final state with ``rho >= 0.9`` reached the target shape."""


def state_image(grid: np.ndarray) -> np.ndarray:
    """The state grid as an RGB image, one pixel per cell, in the paper's grey levels."""
    return np.asarray(STATE_COLOURS[np.clip(grid.astype(int), 0, 3)], dtype=np.uint8)


def overlap_rho(grid: np.ndarray) -> float:
    """The overlap score ``rho(s) = n(s == 3) / n(s != 0)`` of a state grid, 0.0 when no cell is occupied.

    Args:
        grid: The state ``s_t = 2 * M_current + M_target`` (values 0..3).

    Returns:
        The fraction of occupied cells that are overlapped, in [0, 1].
    """
    state = np.asarray(grid).astype(int)
    occupied = int(np.count_nonzero(state))
    return 0.0 if occupied == 0 else int(np.count_nonzero(state == 3)) / occupied


def marked_cell(q_values: np.ndarray | None, action_cell: tuple[int, int] | None = None) -> tuple[int, int] | None:
    """The cell (row, col) a Q-value map marks with the red star.

    Args:
        q_values: The Q-value map (rows x cols), or None.
        action_cell: The chosen grasp cell; when given it wins over the argmax (e.g. an exploratory action).

    Returns:
        ``action_cell`` when given, else the (row, col) of the highest finite Q value (first one on ties), or None
        when there is neither an action nor a finite Q value.
    """
    if action_cell is not None:
        return int(action_cell[0]), int(action_cell[1])
    if q_values is None:
        return None
    q = np.asarray(q_values, dtype=float)
    if q.ndim != 2 or q.size == 0 or not np.isfinite(q).any():
        return None
    flat = int(np.argmax(np.where(np.isfinite(q), q, -np.inf)))
    row, col = np.unravel_index(flat, q.shape)
    return int(row), int(col)


def q_value_map_image(q_values: np.ndarray, *, colourmap: str = Q_COLOURMAP) -> np.ndarray:
    """The Q-value map as an RGB heat map, one pixel per cell, scaled to its own min..max.

    Args:
        q_values: The Q-value map (rows x cols); non-finite cells are drawn black.
        colourmap: A matplotlib colour map name.

    Returns:
        A rows x cols x 3 uint8 image (a constant map is drawn in the colour map's lowest colour).

    Raises:
        ValueError: When ``q_values`` is not a 2-D array.
    """
    q = np.asarray(q_values, dtype=float)
    if q.ndim != 2:
        raise ValueError(f"q_value_map_image: expected a 2-D Q-value map, got shape {q.shape}")
    finite = np.isfinite(q)
    low, high = _finite_range(q)
    span = high - low
    scaled = np.where(finite, (q - low) / span if span > 0 else 0.0, 0.0)
    _pyplot()
    from matplotlib import colormaps

    rgba = colormaps[colourmap](np.clip(scaled, 0.0, 1.0))
    rgb = np.asarray(np.round(rgba[..., :3] * 255.0), dtype=np.uint8)
    rgb[~finite] = 0
    return rgb


def binarize(rgb: np.ndarray) -> np.ndarray:
    """A binary rope mask from a camera image by grey-level (Otsu) thresholding.

    The rope is taken to be the minority side of the threshold (a thin object on a larger background), so both a
    dark rope on a light table and a light rope on a dark one come out white-on-black.

    Args:
        rgb: An HxWx3 (or HxW grey) image.

    Returns:
        An HxW bool mask, True on the rope.
    """
    image = np.asarray(rgb, dtype=float)
    grey = image[..., :3].mean(axis=-1) if image.ndim == 3 else image
    if grey.size == 0 or float(grey.max()) == float(grey.min()):
        return np.zeros(grey.shape, dtype=bool)
    threshold = _otsu_threshold(grey)
    bright = grey > threshold
    return np.asarray(bright if np.count_nonzero(bright) <= bright.size / 2 else ~bright, dtype=bool)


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


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path, dpi: int) -> Path:
    plt = _pyplot()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _finite_range(values: np.ndarray) -> tuple[float, float]:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return 0.0, 0.0
    return float(finite.min()), float(finite.max())


def _otsu_threshold(grey: np.ndarray, bins: int = 256) -> float:
    histogram, edges = np.histogram(grey, bins=bins)
    centres = (edges[:-1] + edges[1:]) / 2.0
    weight_low = np.cumsum(histogram).astype(float)
    weight_high = weight_low[-1] - weight_low
    mass_low = np.cumsum(histogram * centres)
    mean_low = mass_low / np.maximum(weight_low, 1.0)
    mean_high = (mass_low[-1] - mass_low) / np.maximum(weight_high, 1.0)
    between = weight_low * weight_high * (mean_low - mean_high) ** 2
    return float(centres[int(np.argmax(between[:-1]))]) if bins > 1 else float(centres[0])


def _bare(axis: Any) -> None:
    axis.set_xticks([])
    axis.set_yticks([])


def _step_title(k: int, count: int) -> str:
    return f"t={k}" if k < count - 1 else f"t={k} (final)"


def _draw_camera(plt: Any, axis: Any, frame: Frame) -> None:
    axis.imshow(frame.rgb)
    radius = max(3.0, frame.rgb.shape[1] / 60)
    for point, colour in ((frame.grasp_px, "red"), (frame.release_px, "lime")):
        if point is not None:
            axis.add_patch(plt.Circle((float(point[0]), float(point[1])), radius=radius, fill=False, color=colour,
                                      linewidth=1.5))


def _draw_q_map(axis: Any, frame: Frame) -> None:
    if frame.q_values is None:
        axis.text(0.5, 0.5, "no Q map", ha="center", va="center", fontsize=7, transform=axis.transAxes)
        axis.set_facecolor("0.92")
        return
    q = np.asarray(frame.q_values, dtype=float)
    low, high = _finite_range(q)
    axis.imshow(np.where(np.isfinite(q), q, np.nan), cmap=Q_COLOURMAP, vmin=low, vmax=high if high > low else low + 1,
                interpolation="nearest")
    cell = marked_cell(q, frame.action_cell)
    if cell is not None:
        axis.plot([cell[1]], [cell[0]], marker="*", color="red", markersize=9, markeredgecolor="white",
                  markeredgewidth=0.5, linestyle="none")
    axis.set_xlabel(f"Q {low:.2g}..{high:.2g}", fontsize=7)


def _episode_montage_figure(frames: Sequence[Frame], title: str) -> Any:
    plt = _pyplot()
    columns = max(1, len(frames))
    with_q = any(frame.q_values is not None for frame in frames)
    rows = 3 if with_q else 2
    fig, axes = plt.subplots(rows, columns, figsize=(2.2 * columns, 1.6 * rows + 0.4), squeeze=False)
    for k, frame in enumerate(frames):
        camera, state = axes[0][k], axes[1][k]
        _draw_camera(plt, camera, frame)
        state.imshow(state_image(frame.grid), interpolation="nearest")
        state.set_xlabel(f"\u03c1={overlap_rho(frame.grid):.2f}", fontsize=7)
        camera.set_title(_step_title(k, len(frames)), fontsize=8)
        if with_q:
            _draw_q_map(axes[2][k], frame)
    for axis in np.ravel(axes):
        _bare(axis)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def episode_montage(frames: Sequence[Frame], path: Path, *, title: str) -> Path:
    """Write a Fig. 4 style montage of an episode, one column per step.

    Rows: the camera image (grasp point red circle, release point green circle); the state grid with the step's
    overlap score ``rho`` underneath; and, when any frame carries ``q_values``, the Q-value map as a heat map (own
    colour scale per panel, min..max underneath) with the chosen cell (``action_cell``, else the argmax) as a red star.

    Args:
        frames: The episode's frames, in step order.
        path: The PNG to write (parent folders are created).
        title: The figure's title.

    Returns:
        ``path``.
    """
    return _save(_episode_montage_figure(frames, title), path, dpi=90)


def _frame_mask(frame: Frame) -> np.ndarray:
    return np.asarray(frame.mask, dtype=bool) if frame.mask is not None else binarize(frame.rgb)


def _binarized_sequence_figure(frames: Sequence[Frame], title: str) -> Any:
    if not frames:
        raise ValueError("binarized_sequence: no frames to draw")
    plt = _pyplot()
    columns = len(frames)
    fig, axes = plt.subplots(2, columns, figsize=(1.9 * columns, 3.0), squeeze=False)
    for k, frame in enumerate(frames):
        image, state = axes[0][k], axes[1][k]
        image.imshow(_frame_mask(frame), cmap="gray", vmin=0, vmax=1, interpolation="nearest")
        image.set_title(_step_title(k, columns), fontsize=8)
        state.imshow(state_image(frame.grid), interpolation="nearest")
        if k == columns - 1:
            rho = overlap_rho(frame.grid)
            mark = " \u2265 0.9" if rho >= SUCCESS_RHO else ""
            state.set_xlabel(f"\u03c1={rho:.2f}{mark}", fontsize=8)
        _bare(image)
        _bare(state)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def binarized_sequence(frames: Sequence[Frame], path: Path, *, title: str) -> Path:
    """Write a Fig. 7-8 style sequence: per step the binarized image above the state grid.

    The binarized image is the frame's ``mask`` white-on-black, or a grey-level thresholding of its ``rgb`` when it
    has no mask; the final state is labelled with its overlap score ``rho``.

    Args:
        frames: The episode's frames, in step order.
        path: The PNG to write (parent folders are created).
        title: The figure's title.

    Returns:
        ``path``.

    Raises:
        ValueError: When ``frames`` is empty.
    """
    return _save(_binarized_sequence_figure(frames, title), path, dpi=90)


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


def _training_curves_figure(metrics: Sequence[Mapping[str, Any]], title: str) -> Any:
    if not metrics:
        raise ValueError("training_curves: metrics is empty, there is no training transition to plot")
    plt = _pyplot()
    xs = np.asarray([_number(m.get("transition")) if _number(m.get("transition")) is not None else float(i)
                     for i, m in enumerate(metrics)], dtype=float)
    spans = demonstration_spans(xs.tolist(), [m.get("phase") for m in metrics])
    fig, axes = plt.subplots(4, 1, figsize=(7.0, 8.0), sharex=True)
    reward_axis, loss_axis, rho_axis, epsilon_axis = axes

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

    x, rho = _series(metrics, xs, "rho")
    if rho.size:
        rho_axis.plot(x, rho, marker=".", markersize=3, linewidth=0.6, color="tab:green", label="\u03c1")
    x, threshold = _series(metrics, xs, "threshold")
    if threshold.size:
        rho_axis.step(x, threshold, where="post", color="black", linewidth=1.2, label="curriculum threshold")
    if not rho.size and not threshold.size:
        _no_data(rho_axis, "overlap score")
    rho_axis.set_ylabel("overlap \u03c1")
    rho_axis.set_ylim(-0.02, 1.02)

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


def training_curves(metrics: Sequence[Mapping[str, Any]], path: Path, *, title: str = "") -> Path:
    """Write the training curves: reward, loss, overlap score with the curriculum threshold, and epsilon.

    One dict per training transition with keys ``transition`` (int), ``phase`` (``"demonstration"`` or
    ``"autonomous"``), ``reward``, ``rho``, ``threshold`` and optionally ``loss``, ``epsilon``, ``td_error``
    (drawn as ``|td_error|`` with the loss) and ``q_mean`` (drawn on a right-hand axis of the epsilon panel). Missing,
    None or non-finite values are skipped. Panels: reward (points and a trailing moving average); loss (log scale when
    every value is positive); ``rho`` with the curriculum threshold as a step line; epsilon. The demonstration phase
    is shaded grey in every panel.

    Args:
        metrics: The per-transition metrics, in training order.
        path: The PNG to write (parent folders are created).
        title: The figure's title (none when empty).

    Returns:
        ``path``.

    Raises:
        ValueError: When ``metrics`` is empty.
    """
    return _save(_training_curves_figure(metrics, title), path, dpi=100)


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
                  | None = None, ceiling: float | None = None) -> Path:
    """Write success rate versus step budget, one line per policy (``curves[name][k-1]`` = rate within k steps).

    ``ceiling`` (a fraction) draws the best any policy can reach as a dashed line.
    """
    plt = _pyplot()
    fig, axis = plt.subplots(figsize=(5.5, 3.6))
    if ceiling is not None:
        axis.axhline(ceiling * 100.0, color="grey", linestyle="--", linewidth=1.0,
                     label="rope laid in the target (ceiling)")
    for name, rates in curves.items():
        axis.plot(np.arange(1, len(rates) + 1), np.asarray(rates) * 100.0, marker=".", label=name)
    _solved_axes(axis, references, xlabel="step budget")
    fig.tight_layout()
    return _save(fig, path, dpi=110)


def training_budget_curve(rows: Sequence[Mapping[str, Any]], path: Path, *, title: str = "",
                          references: Mapping[str, tuple[float, float]] | None = None) -> Path:
    """Write success within each milestone against training transitions (rows of :func:`runner.budget_curve`).

    Each row needs ``transitions`` and ``success_within`` (milestone -> fraction); ``references`` maps a
    label to a (transitions, fraction) point drawn as a star (a published result).
    """
    plt = _pyplot()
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
    return _save(fig, path, dpi=110)
