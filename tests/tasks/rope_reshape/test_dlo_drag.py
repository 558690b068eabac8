"""Follow-the-leader drag model of a rope on a table."""

from __future__ import annotations

import numpy as np
import pytest

from manipipe.core.errors import InvalidInputError
from manipipe.plugins.tasks.rope_reshape.dlo.drag import follow_the_leader, spread_displacement, stiff_drag


def straight(n=11):
    return np.column_stack([np.linspace(0.0, 1.0, n), np.zeros(n)])


def test_slack_rope_only_moves_the_point_when_nothing_is_pulled():
    rope = np.array([[0.0, 0.0], [0.05, 0.0], [0.1, 0.0]])  # segments shorter than the rest length
    moved = follow_the_leader(rope, 2, [0.12, 0.0], segment=0.1)
    np.testing.assert_allclose(moved, [[0.0, 0.0], [0.05, 0.0], [0.12, 0.0]])


def test_a_taut_rope_is_pulled_along_and_keeps_its_segment_lengths():
    rope = straight()
    moved = follow_the_leader(rope, 10, [1.0, 0.5], segment=0.1)
    np.testing.assert_allclose(moved[10], [1.0, 0.5])
    gaps = np.linalg.norm(np.diff(moved, axis=0), axis=1)
    assert np.all(gaps <= 0.1 + 1e-12)
    np.testing.assert_allclose(gaps, 0.1, atol=1e-9)  # everything was pulled taut
    assert moved[0, 0] > 0.0  # even the far end followed


def test_moving_the_middle_pulls_both_sides():
    rope = straight()
    moved = follow_the_leader(rope, 5, [0.5, 0.3], segment=0.1)
    assert moved[4, 1] > 0 and moved[6, 1] > 0
    np.testing.assert_allclose(moved[4, 1], moved[6, 1])  # symmetric


def test_bad_input():
    with pytest.raises(InvalidInputError, match="index"):
        follow_the_leader(straight(), 11, [0.0, 0.0], segment=0.1)
    with pytest.raises(InvalidInputError, match="segment"):
        follow_the_leader(straight(), 1, [0.0, 0.0], segment=0.0)


def test_spread_displacement_keeps_the_moved_point_and_spreads_to_its_neighbours():
    moves = np.zeros((11, 2))
    moves[5] = [0.0, 0.2]
    spread = spread_displacement(moves, 5, bend=2.0)
    np.testing.assert_allclose(spread[5], [0.0, 0.2])
    assert spread[4, 1] > 0.05 and spread[6, 1] > 0.05  # the neighbours now follow
    assert spread[4, 1] > spread[2, 1] > spread[0, 1] >= 0.0  # less and less farther along the rope
    np.testing.assert_allclose(spread[4], spread[6])  # symmetric
    np.testing.assert_allclose(spread_displacement(moves, 5, bend=0.0), moves)


def test_stiff_drag_is_follow_the_leader_without_bend_and_pins_the_moved_point():
    rope = np.array([[0.0, 0.0], [0.05, 0.0], [0.1, 0.0], [0.15, 0.0], [0.2, 0.0]])  # slack: nothing is pulled
    np.testing.assert_allclose(stiff_drag(rope, 2, [0.1, 0.03], segment=0.1, bend=0.0),
                               follow_the_leader(rope, 2, [0.1, 0.03], segment=0.1))
    stiff = stiff_drag(rope, 2, [0.1, 0.03], segment=0.1, bend=1.5)
    np.testing.assert_allclose(stiff[2], [0.1, 0.03])
    assert 0.0 < stiff[1, 1] < 0.03 and 0.0 < stiff[3, 1] < 0.03  # a bent rope, not a kink


def test_spread_bad_input():
    with pytest.raises(InvalidInputError, match="bend"):
        spread_displacement(np.zeros((3, 2)), 1, bend=-1.0)
    with pytest.raises(InvalidInputError, match="index"):
        stiff_drag(straight(), 11, [0.0, 0.0], segment=0.1, bend=1.0)
