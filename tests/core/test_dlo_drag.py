"""Follow-the-leader drag model of a rope on a table."""

from __future__ import annotations

import numpy as np
import pytest

from manipipe.core.dlo.drag import follow_the_leader
from manipipe.core.errors import InvalidInputError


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
