from __future__ import annotations

import math

import numpy as np
import pytest

from manipipe.core.errors import InvalidInputError
from manipipe.plugins.tasks.rope_reshape.dlo import (
    ReleasePlan,
    cell_bounds,
    cell_of_pixel,
    oriented_angle,
    plan_projection_release,
    project_release,
    projection_index,
    release_rotation,
    window_line_angle,
    wrap_angle,
)

PI = math.pi


@pytest.mark.parametrize(
    ("n", "m", "expected"),
    [
        # s1 = floor(k1 * 9/5 + 1/2): 2.3 -> 2, 4.1 -> 4, 5.9 -> 5, 7.7 -> 7, 9.5 -> 9 (1-based)
        (5, 9, [1, 3, 4, 6, 8]),
        # 1-based 0.9 -> 0 (clamped to 1), 1.3, 1.7, 2.1, 2.5, 2.9, 3.3, 3.7, 4.1, 4.5
        (10, 4, [0, 0, 0, 1, 1, 1, 2, 2, 3, 3]),
        (9, 5, [0, 0, 1, 1, 2, 2, 3, 3, 4]),
        # exact halves (0.5 + 0.5 = 1, 1.5 + 0.5 = 2) round up, computed exactly
        (4, 2, [0, 0, 1, 1]),
        (7, 7, list(range(7))),
        (1, 3, [2]),
    ],
)
def test_projection_index_by_hand(n, m, expected):
    assert [projection_index(k, n=n, m=m) for k in range(n)] == expected


@pytest.mark.parametrize(("k", "n", "m", "fragment"), [(5, 5, 9, "k"), (-1, 5, 9, "k"), (0, 0, 9, "n"), (0, 5, 0, "m")])
def test_projection_index_validation(k, n, m, fragment):
    with pytest.raises(InvalidInputError, match=fragment):
        projection_index(k, n=n, m=m)


CURRENT = np.array([[float(x), 0.0] for x in range(5)])  # A = (0, 0)
TARGET = np.array([[8.0 - i, 10.0] for i in range(9)])  # ends (8, 10) and (0, 10)


def test_project_release_reverses_target_whose_far_end_is_closer():
    # (0, 10) is closer to A than (8, 10): oriented target runs (0, 10) -> (8, 10).
    index, point = project_release(CURRENT, TARGET, 2)
    assert index == 4
    assert point.tolist() == [4.0, 10.0]
    assert project_release(CURRENT, TARGET, 0)[1].tolist() == [1.0, 10.0]
    assert project_release(CURRENT, TARGET, 4)[1].tolist() == [8.0, 10.0]


def test_project_release_keeps_target_order():
    current = np.array([[9.0 - x, 0.0] for x in range(5)])  # A = (9, 0): closer to (8, 10)
    index, point = project_release(current, TARGET, 0)
    assert index == 1
    assert point.tolist() == [7.0, 10.0]


def line_mask(kind: str) -> np.ndarray:
    mask = np.zeros((10, 10), dtype=bool)
    idx = np.arange(10)
    if kind == "diagonal":
        mask[idx, idx] = True
    elif kind == "anti":
        mask[9 - idx, idx] = True
    elif kind == "horizontal":
        mask[4, :] = True
    elif kind == "vertical":
        mask[:, 7] = True
    return mask


@pytest.mark.parametrize(
    ("kind", "angle"), [("diagonal", PI / 4), ("anti", -PI / 4), ("horizontal", 0.0), ("vertical", PI / 2)]
)
def test_window_line_angle_exact(kind, angle):
    assert window_line_angle(line_mask(kind), (0, 10, 0, 10)) == angle


def test_window_line_angle_slope_half():
    mask = np.zeros((10, 20), dtype=bool)
    for k in range(10):
        mask[k, 2 * k] = True  # dv/du = 1/2
    assert window_line_angle(mask, (0, 10, 0, 20)) == pytest.approx(math.atan2(1.0, 2.0), abs=1e-12)


def test_window_line_angle_uses_only_the_window():
    mask = line_mask("horizontal") | line_mask("vertical")
    assert window_line_angle(mask, (0, 3, 5, 10)) == PI / 2  # only the vertical line's top
    assert window_line_angle(mask, (3, 6, 0, 5)) == 0.0  # only the horizontal line's left part


def test_window_line_angle_none_cases():
    mask = np.zeros((10, 10), dtype=bool)
    assert window_line_angle(mask, (0, 10, 0, 10)) is None
    mask[3, 3] = True
    assert window_line_angle(mask, (0, 10, 0, 10)) is None  # one pixel
    mask[3:5, 3:5] = True
    assert window_line_angle(mask, (0, 10, 0, 10)) is None  # isotropic block: no direction


def test_window_line_angle_validation():
    with pytest.raises(InvalidInputError, match="bounds"):
        window_line_angle(np.zeros((10, 10)), (0, 11, 0, 10))
    with pytest.raises(InvalidInputError, match="bounds"):
        window_line_angle(np.zeros((10, 10)), (5, 5, 0, 10))
    with pytest.raises(InvalidInputError, match="mask"):
        window_line_angle(np.zeros(10), (0, 1, 0, 1))


@pytest.mark.parametrize(
    ("angle", "tangent", "expected"),
    [
        (PI / 4, (1.0, 1.0), PI / 4),
        (PI / 4, (-1.0, -1.0), -3 * PI / 4),
        (PI / 2, (0.0, -1.0), -PI / 2),
        (0.0, (-1.0, 0.0), PI),
        (0.0, (0.0, 1.0), 0.0),  # perpendicular: keep
    ],
)
def test_oriented_angle(angle, tangent, expected):
    assert oriented_angle(angle, tangent) == pytest.approx(expected, abs=1e-15)


def test_wrap_and_rotation():
    assert wrap_angle(3 * PI) == PI
    assert wrap_angle(-PI) == PI
    assert wrap_angle(2 * PI) == 0.0
    assert release_rotation(0.0, PI / 2) == PI / 2
    assert release_rotation(3 * PI / 4, -3 * PI / 4) == pytest.approx(PI / 2, abs=1e-15)
    with pytest.raises(InvalidInputError, match="tangent"):
        oriented_angle(0.0, (0.0, 0.0))


# A 20 x 32 image (2 x 2 pixel cells of a 10 x 16 grid): the current rope lies along row 5,
# the target rope along column 10.
H, W = 20, 32
CURRENT_MASK = np.zeros((H, W), dtype=bool)
CURRENT_MASK[5, :] = True
TARGET_MASK = np.zeros((H, W), dtype=bool)
TARGET_MASK[:, 10] = True
CURRENT_PX = np.array([[0.5 + 7.75 * i, 5.5] for i in range(5)])  # left to right, A = (0.5, 5.5)
TARGET_PX = np.array([[10.5, 19.5 - 2.375 * i] for i in range(9)])  # bottom to top


def bounds_at(point) -> tuple[int, int, int, int]:
    i, j = cell_of_pixel(point[0], point[1], height=H, width=W)
    return cell_bounds(i, j, height=H, width=W)


def plan(current, target, current_mask=CURRENT_MASK, target_mask=TARGET_MASK) -> ReleasePlan:
    return plan_projection_release(
        current_path=current,
        target_path=target,
        grasp_index=2,
        current_mask=current_mask,
        target_mask=target_mask,
        grasp_bounds=bounds_at(current[2]),
        release_bounds=bounds_at((10.5, 10.0)),
    )


def test_plan_projection_release():
    # A* = (10.5, 0.5) (distance sqrt(125) < sqrt(296)): the target is reversed and runs down the image.
    result = plan(CURRENT_PX, TARGET_PX)
    assert result.release_index == 4  # projection_index(2, n=5, m=9)
    assert result.release_point.tolist() == [10.5, 10.0]
    assert result.grasp_angle == 0.0  # horizontal fit, current runs +u
    assert result.release_angle == PI / 2  # vertical fit, oriented target runs +v
    assert result.rotation == PI / 2
    assert plan(CURRENT_PX, TARGET_PX[::-1]) == result  # the target's stored order does not matter


def test_plan_angle_flips_by_pi_when_current_runs_the_other_way():
    # A = (31.5, 5.5): A* is still (10.5, 0.5) (sqrt(466) < sqrt(637)).
    result = plan(CURRENT_PX[::-1], TARGET_PX)
    assert result.release_index == 4
    assert result.release_point.tolist() == [10.5, 10.0]
    assert result.grasp_angle == PI  # same line fit (0), flipped to follow the path
    assert result.release_angle == PI / 2
    assert result.rotation == -PI / 2


def test_plan_falls_back_to_path_tangent_without_pixels():
    empty = np.zeros((H, W), dtype=bool)
    result = plan(CURRENT_PX, TARGET_PX, current_mask=empty, target_mask=empty)
    assert result.grasp_angle == 0.0
    assert result.release_angle == PI / 2
    assert result.rotation == PI / 2


def test_plan_validation():
    with pytest.raises(InvalidInputError, match="grasp_index"):
        plan_projection_release(
            current_path=CURRENT_PX,
            target_path=TARGET_PX,
            grasp_index=5,
            current_mask=CURRENT_MASK,
            target_mask=TARGET_MASK,
            grasp_bounds=(0, 2, 0, 2),
            release_bounds=(0, 2, 0, 2),
        )
    with pytest.raises(InvalidInputError, match="release_bounds"):
        plan_projection_release(
            current_path=CURRENT_PX,
            target_path=TARGET_PX,
            grasp_index=0,
            current_mask=CURRENT_MASK,
            target_mask=TARGET_MASK,
            grasp_bounds=(0, 2, 0, 2),
            release_bounds=(0, 2, 0, 99),
        )
