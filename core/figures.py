"""Figures of a run: per-episode montages (paper Figs. 4, 7-8 style) and success-rate curves (PNG).

State cells are drawn like the paper's figures: black background (0), dark grey target only (1),
white current only (2), light grey overlap (3). On camera images the grasp point is a red circle
and the release point a green one.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .pipeline import Frame

STATE_COLOURS = np.array([[0, 0, 0], [90, 90, 90], [255, 255, 255], [190, 190, 190]], dtype=np.uint8)
"""RGB of state values 0 (background), 1 (target only), 2 (current only), 3 (overlap)."""


def state_image(grid: np.ndarray) -> np.ndarray:
    """The state grid as an RGB image, one pixel per cell, in the paper's grey levels."""
    return np.asarray(STATE_COLOURS[np.clip(grid.astype(int), 0, 3)], dtype=np.uint8)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def episode_montage(frames: Sequence[Frame], path: Path, *, title: str) -> Path:
    """Write a montage: per step the camera image (grasp red, release green) above the state grid."""
    plt = _pyplot()
    columns = max(1, len(frames))
    fig, axes = plt.subplots(2, columns, figsize=(2.2 * columns, 3.2), squeeze=False)
    for k, frame in enumerate(frames):
        top, bottom = axes[0][k], axes[1][k]
        top.imshow(frame.rgb)
        if frame.grasp_px is not None:
            top.add_patch(plt.Circle(tuple(frame.grasp_px), radius=max(3, frame.rgb.shape[1] / 60), fill=False,
                                     color="red", linewidth=1.5))
        if frame.release_px is not None:
            top.add_patch(plt.Circle(tuple(frame.release_px), radius=max(3, frame.rgb.shape[1] / 60), fill=False,
                                     color="lime", linewidth=1.5))
        bottom.imshow(state_image(frame.grid), interpolation="nearest")
        top.set_title(f"t={k}" if k < len(frames) - 1 else f"t={k} (final)", fontsize=8)
        for axis in (top, bottom):
            axis.set_xticks([])
            axis.set_yticks([])
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def success_curve(curves: Mapping[str, Sequence[float]], path: Path, *, references: Mapping[str, tuple[int, float]]
                  | None = None) -> Path:
    """Write success rate versus step budget, one line per policy (``curves[name][k-1]`` = rate within k steps)."""
    plt = _pyplot()
    fig, axis = plt.subplots(figsize=(5.5, 3.6))
    for name, rates in curves.items():
        axis.plot(np.arange(1, len(rates) + 1), np.asarray(rates) * 100.0, marker=".", label=name)
    for label, (steps, rate) in (references or {}).items():
        axis.scatter([steps], [rate * 100.0], marker="*", s=90, color="black", zorder=5)
        axis.annotate(label, (steps, rate * 100.0), textcoords="offset points", xytext=(4, -10), fontsize=7)
    axis.set_xlabel("step budget")
    axis.set_ylabel("scenarios solved (%)")
    axis.set_ylim(-2, 102)
    axis.grid(alpha=0.3)
    axis.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
