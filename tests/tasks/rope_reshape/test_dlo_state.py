from __future__ import annotations

import numpy as np
import pytest

from manipipe.core.errors import InvalidInputError
from manipipe.plugins.tasks.rope_reshape.dlo import (
    CELL_BACKGROUND,
    CELL_CURRENT_ONLY,
    CELL_OVERLAP,
    CELL_TARGET_ONLY,
    combine_state,
    is_void_grasp,
    overlap_score,
    reshaping_reward,
)

# n(s == 3) = 2, n(s != 0) = 5 -> rho = 0.4
S_T = np.array([[3, 3, 2, 0], [1, 2, 0, 0], [0, 0, 0, 0]], dtype=np.uint8)
# cell (0, 2) became overlapped: n(s == 3) = 3, n(s != 0) = 5 -> rho' = 0.6
S_BETTER = np.array([[3, 3, 3, 0], [1, 2, 0, 0], [0, 0, 0, 0]], dtype=np.uint8)
# one overlap lost and a new current-only cell: n3 = 1, n != 0 = 6 -> rho' = 1/6
S_WORSE = np.array([[3, 2, 2, 0], [1, 2, 0, 2], [0, 0, 0, 0]], dtype=np.uint8)


def test_constants_match_eq_2():
    assert (CELL_BACKGROUND, CELL_TARGET_ONLY, CELL_CURRENT_ONLY, CELL_OVERLAP) == (0, 1, 2, 3)


def test_combine_state_eq_1():
    current = np.array([[1, 0], [1, 0]], dtype=np.uint8)
    target = np.array([[1, 1], [0, 0]], dtype=np.uint8)
    state = combine_state(current, target)
    assert state.dtype == np.uint8
    assert state.tolist() == [[3, 1], [2, 0]]
    assert combine_state(current.astype(bool), target.astype(bool)).tolist() == [[3, 1], [2, 0]]


def test_overlap_score_by_counts():
    assert overlap_score(S_T) == 0.4
    assert overlap_score(S_BETTER) == 0.6
    assert overlap_score(S_WORSE) == 1 / 6
    assert overlap_score(np.full((10, 16), 3)) == 1.0
    assert overlap_score(np.zeros((10, 16), dtype=np.uint8)) == 0.0  # nothing occupied: defined as 0


@pytest.mark.parametrize(("cell", "void"), [((0, 0), False), ((0, 2), False), ((1, 0), True), ((0, 3), True)])
def test_is_void_grasp(cell, void):
    assert is_void_grasp(S_T, cell) is void


def test_reward_when_overlap_increases():
    # k * (1 + (0.6 - 0.4) / (1 - 0.4)) = 10 * 4/3
    assert reshaping_reward(S_T, (0, 2), S_BETTER) == pytest.approx(40.0 / 3.0, rel=1e-12)
    assert reshaping_reward(S_T, (0, 2), S_BETTER, k=3.0) == pytest.approx(4.0, rel=1e-12)
    # Also valid when grasping an already overlapped cell.
    assert reshaping_reward(S_T, (0, 0), S_BETTER) == pytest.approx(40.0 / 3.0, rel=1e-12)


def test_reward_from_zero_to_full_overlap():
    empty_overlap = np.array([[2, 1]], dtype=np.uint8)  # rho = 0
    full = np.array([[3, 0]], dtype=np.uint8)  # rho' = 1
    assert reshaping_reward(empty_overlap, (0, 0), full) == 20.0


def test_reward_half_k_when_overlap_does_not_increase():
    assert reshaping_reward(S_T, (0, 2), S_T) == 5.0
    assert reshaping_reward(S_T, (0, 2), S_WORSE) == 5.0
    assert reshaping_reward(S_T, (1, 1), S_WORSE, k=3.0) == 1.5


def test_reward_zero_for_void_grasp():
    assert reshaping_reward(S_T, (1, 0), S_BETTER) == 0.0  # target-only cell
    assert reshaping_reward(S_T, (2, 3), S_BETTER) == 0.0  # background cell


@pytest.mark.parametrize(
    ("call", "fragment"),
    [
        (lambda: combine_state(np.zeros((2, 2)), np.zeros((2, 3))), "target_grid.*shape"),
        (lambda: combine_state(np.full((2, 2), 2), np.zeros((2, 2))), "current_grid.*0 and 1"),
        (lambda: overlap_score(np.array([[4]])), r"s.*\{0, 1, 2, 3\}"),
        (lambda: overlap_score(np.zeros(5)), "2-D"),
        (lambda: is_void_grasp(S_T, (3, 0)), "cell"),
        (lambda: is_void_grasp(S_T, (0,)), "cell"),
        (lambda: reshaping_reward(S_T, (0, 2), np.zeros((2, 2))), "s_next.*shape"),
        (lambda: reshaping_reward(S_T, (0, 2), S_BETTER, k=float("nan")), "k"),
    ],
)
def test_validation(call, fragment):
    with pytest.raises(InvalidInputError, match=fragment):
        call()
