"""Tests of the rope figures (Fig. 4 montages, Fig. 7-8 binarized sequences) and core's training and success curves."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.image as mpimg
import matplotlib.pyplot as plt
import numpy as np
import pytest

from manipipe.core import figures as core_figures
from manipipe.core.episode import Frame
from manipipe.plugins.tasks.rope_reshape import figures

ROWS, COLS = 10, 16
H, W = 20, 32


def _grid(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, 4, size=(ROWS, COLS))


def _frame(seed: int, *, q: bool = False, mask: bool = False, action: tuple[int, int] | None = None) -> Frame:
    rng = np.random.default_rng(seed)
    rgb = np.full((H, W, 3), 230, dtype=np.uint8)
    rgb[8:11, 4:28] = 20  # a dark "rope" on a light table
    return Frame(
        rgb=rgb,
        grid=_grid(seed),
        grasp_px=np.array([6.0, 9.0]),
        release_px=np.array([20.0, 12.0]) if seed % 2 == 0 else None,
        q_values=rng.normal(size=(ROWS, COLS)) if q else None,
        mask=(rgb[..., 0] < 100) if mask else None,
        action_cell=action,
    )


def _read(path: Path) -> np.ndarray:
    assert path.is_file() and path.stat().st_size > 0
    image = mpimg.imread(path)
    assert image.ndim == 3 and image.shape[0] > 10 and image.shape[1] > 10
    return image


def _image_axes(fig) -> int:
    return sum(1 for axis in fig.axes if axis.get_images())


# ---------------------------------------------------------------- pure helpers


def test_overlap_rho_counts_overlap_among_occupied_cells():
    grid = np.array([[0, 1, 2, 3], [3, 3, 0, 0]])
    assert figures.overlap_rho(grid) == pytest.approx(3 / 5)
    assert figures.overlap_rho(np.zeros((3, 4), dtype=int)) == 0.0


def test_marked_cell_is_argmax_unless_an_action_is_given():
    q = np.zeros((ROWS, COLS))
    q[7, 3] = 2.5
    q[1, 1] = np.nan
    assert figures.marked_cell(q) == (7, 3)
    assert figures.marked_cell(q, (2, 9)) == (2, 9)
    assert figures.marked_cell(None) is None
    assert figures.marked_cell(np.full((2, 2), np.nan)) is None


def test_q_value_map_image_scales_each_map_to_its_own_range():
    q = np.arange(ROWS * COLS, dtype=float).reshape(ROWS, COLS)
    image = figures.q_value_map_image(q)
    assert image.shape == (ROWS, COLS, 3) and image.dtype == np.uint8
    assert not np.array_equal(image[0, 0], image[-1, -1])
    np.testing.assert_array_equal(figures.q_value_map_image(q * 100 + 7), image)
    with pytest.raises(ValueError, match="2-D"):
        figures.q_value_map_image(np.zeros(5))


def test_binarize_takes_the_rope_as_the_minority_side():
    dark_rope = _frame(0).rgb
    mask = figures.binarize(dark_rope)
    assert mask.shape == (H, W) and mask[9, 10] and not mask[0, 0]
    np.testing.assert_array_equal(figures.binarize(255 - dark_rope), mask)
    assert not figures.binarize(np.zeros((H, W, 3), dtype=np.uint8)).any()


def test_moving_average_is_trailing():
    np.testing.assert_allclose(core_figures.moving_average([1.0, 3.0, 5.0, 7.0], 2), [1.0, 2.0, 4.0, 6.0])
    with pytest.raises(ValueError):
        core_figures.moving_average([1.0], 0)


def test_demonstration_spans_cover_each_run():
    spans = core_figures.demonstration_spans([0, 1, 2, 3, 4], ["demonstration"] * 2 + ["autonomous"] * 3)
    assert spans == [(-0.5, 1.5)]
    assert core_figures.demonstration_spans([0, 1], ["autonomous"] * 2) == []


# ---------------------------------------------------------------- episode montage (Fig. 4)


def test_montage_has_q_row_only_with_q_values(tmp_path):
    plain = [_frame(k) for k in range(3)]
    with_q = [_frame(k, q=True) for k in range(3)]
    fig = figures._episode_montage_figure(plain, "plain")
    assert len(fig.axes) == 2 * 3 and _image_axes(fig) == 2 * 3
    plt.close(fig)
    fig = figures._episode_montage_figure(with_q, "q")
    assert len(fig.axes) == 3 * 3 and _image_axes(fig) == 3 * 3
    plt.close(fig)

    small = _read(figures.episode_montage(plain, tmp_path / "a" / "plain.png", title="plain"))
    tall = _read(figures.episode_montage(with_q, tmp_path / "a" / "q.png", title="with Q"))
    assert tall.shape[0] > small.shape[0] and tall.shape[1] == small.shape[1]
    wider = _read(figures.episode_montage([_frame(k) for k in range(5)], tmp_path / "wide.png", title="w"))
    assert wider.shape[1] > small.shape[1]


def test_montage_star_on_marked_cell_and_rho_under_state(tmp_path):
    q_frame = _frame(1, q=True)
    chosen = _frame(2, q=True, action=(4, 5))
    frames = [q_frame, chosen, _frame(3)]  # the last frame has no Q map: its panel says so
    fig = figures._episode_montage_figure(frames, "stars")
    axes = np.asarray(fig.axes).reshape(3, 3)
    expected = [figures.marked_cell(q_frame.q_values), (4, 5)]
    for k, cell in enumerate(expected):
        stars = [line for line in axes[2][k].get_lines() if line.get_marker() == "*"]
        assert len(stars) == 1
        assert (stars[0].get_ydata()[0], stars[0].get_xdata()[0]) == cell
    assert not axes[2][2].get_lines()
    for k, frame in enumerate(frames):
        assert axes[1][k].get_xlabel() == f"\u03c1={figures.overlap_rho(frame.grid):.2f}"
    plt.close(fig)
    _read(figures.episode_montage(frames, tmp_path / "stars.png", title="stars"))


# ---------------------------------------------------------------- binarized sequence (Figs. 7-8)


def test_binarized_sequence_panels_and_final_rho(tmp_path):
    frames = [_frame(k, mask=k % 2 == 0) for k in range(4)]
    fig = figures._binarized_sequence_figure(frames, "seq")
    assert len(fig.axes) == 2 * 4
    axes = np.asarray(fig.axes).reshape(2, 4)
    mask_image = axes[0][0].get_images()[0].get_array()
    np.testing.assert_array_equal(np.asarray(mask_image, dtype=bool), frames[0].mask)
    thresholded = axes[0][1].get_images()[0].get_array()
    np.testing.assert_array_equal(np.asarray(thresholded, dtype=bool), figures.binarize(frames[1].rgb))
    assert f"{figures.overlap_rho(frames[-1].grid):.2f}" in axes[1][3].get_xlabel()
    assert axes[1][0].get_xlabel() == ""
    plt.close(fig)

    short = _read(figures.binarized_sequence(frames[:2], tmp_path / "b" / "short.png", title="short"))
    long = _read(figures.binarized_sequence(frames, tmp_path / "b" / "long.png", title="long"))
    assert long.shape[1] > short.shape[1]
    with pytest.raises(ValueError, match="no frames"):
        figures.binarized_sequence([], tmp_path / "none.png", title="none")


# ---------------------------------------------------------------- training curves


def _metrics(count: int, *, full: bool) -> list[dict[str, object]]:
    rows: list[dict[str, object]] = []
    for t in range(count):
        row: dict[str, object] = {"transition": t, "phase": "demonstration" if t < count // 3 else "autonomous",
                                  "reward": float(np.sin(t)), "rho": min(1.0, t / count),
                                  "threshold": 0.5 if t < count // 2 else 0.7}
        if full:
            row.update(loss=1.0 / (t + 1), epsilon=max(0.05, 1.0 - t / count), td_error=-0.1 * t,
                       q_mean=0.01 * t if t % 5 else None)
        rows.append(row)
    return rows


def test_training_curves_full_metrics(tmp_path):
    metrics = _metrics(30, full=True)
    fig = core_figures._training_curves_figure(metrics, "train", "rho", "overlap")
    assert len(fig.axes) == 5  # four panels + the mean-Q axis on the epsilon panel
    assert fig.axes[1].get_yscale() == "linear"  # |td_error| is 0 at t=0, so no log scale
    plt.close(fig)
    for row in metrics:
        row.pop("td_error")
    fig = core_figures._training_curves_figure(metrics, "", "rho", "overlap")
    assert fig.axes[1].get_yscale() == "log"
    plt.close(fig)
    _read(core_figures.training_curves(metrics, tmp_path / "t" / "curves.png", title="DQN", progress_key="rho"))


def test_training_curves_without_optional_keys(tmp_path):
    metrics = _metrics(12, full=False)
    metrics[3]["reward"] = None
    del metrics[4]["rho"]
    fig = core_figures._training_curves_figure(metrics, "", "rho", "overlap")
    assert len(fig.axes) == 4
    assert fig.axes[1].get_yscale() == "linear"
    plt.close(fig)
    _read(core_figures.training_curves(metrics, tmp_path / "minimal.png"))


def test_training_curves_rejects_empty_metrics(tmp_path):
    with pytest.raises(ValueError, match="empty"):
        core_figures.training_curves([], tmp_path / "empty.png")
    assert not (tmp_path / "empty.png").exists()


def test_success_curve_still_writes(tmp_path):
    path = core_figures.success_curve({"dqn": [0.1, 0.5, 0.8]}, tmp_path / "s.png", references={"paper": (2, 0.7)})
    _read(path)
