from __future__ import annotations

import math

import numpy as np
import pytest

from manipipe.core.errors import InvalidInputError
from manipipe.plugins.tasks.rope_reshape.dlo import (
    nearest_path_index,
    orient_like,
    path_endpoints,
    path_length,
    path_tangent,
    resample_path,
    scale_to_length,
)


def test_path_length_by_hand():
    assert path_length([[0.0, 0.0], [3.0, 4.0], [3.0, 10.0]]) == 11.0


def test_resample_straight_and_corner():
    np.testing.assert_allclose(
        resample_path([[0.0, 0.0], [10.0, 0.0]], 6), [[0, 0], [2, 0], [4, 0], [6, 0], [8, 0], [10, 0]]
    )
    np.testing.assert_allclose(
        resample_path([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]], 5), [[0, 0], [2, 0], [4, 0], [4, 2], [4, 4]]
    )


def test_resample_ignores_duplicate_points():
    np.testing.assert_allclose(resample_path([[0.0, 0.0], [0.0, 0.0], [4.0, 0.0]], 3), [[0, 0], [2, 0], [4, 0]])


def test_resample_keeps_end_points_exactly():
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1.0, 1.0, size=(17, 2))
    out = resample_path(pts, 64)
    assert out.shape == (64, 2)
    assert np.array_equal(out[0], pts[0])
    assert np.array_equal(out[-1], pts[-1])
    steps = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert np.all(steps <= path_length(pts) / 63 + 1e-12)


def test_path_endpoints():
    a, b = path_endpoints([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    assert a.tolist() == [1.0, 2.0]
    assert b.tolist() == [5.0, 6.0]


def test_orient_like_reverses_when_far_end_is_closer_to_a():
    target = [[10.0, 0.0], [5.0, 0.0], [0.0, 0.0]]
    current = [[1.0, 1.0], [5.0, 5.0]]  # A = (1, 1): target end (0, 0) is closer than (10, 0)
    assert orient_like(target, current).tolist() == [[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]]


def test_orient_like_keeps_order_when_first_end_is_closer():
    target = [[0.0, 0.0], [10.0, 0.0]]
    assert orient_like(target, [[2.0, 0.0], [2.0, 5.0]]).tolist() == target


def test_orient_like_keeps_order_on_tie():
    target = [[-1.0, 0.0], [1.0, 0.0]]
    assert orient_like(target, [[0.0, 0.0], [0.0, 5.0]]).tolist() == target


def test_nearest_path_index():
    path = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]
    assert nearest_path_index(path, [1.4, 3.0]) == 1
    assert nearest_path_index(path, [0.5, 0.0]) == 0  # tie -> first
    assert nearest_path_index(path, [9.0, 0.0]) == 2


def test_path_tangent():
    path = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]
    np.testing.assert_allclose(path_tangent(path, 1), [1 / math.sqrt(2), 1 / math.sqrt(2)])
    assert path_tangent(path, 0).tolist() == [1.0, 0.0]
    assert path_tangent(path, 2).tolist() == [0.0, 1.0]
    # Reversing the path flips the tangent.
    assert path_tangent(path[::-1], 0).tolist() == [0.0, -1.0]
    # Duplicate neighbour: falls back to the next non-zero difference.
    assert path_tangent([[0.0, 0.0], [0.0, 0.0], [2.0, 0.0]], 0).tolist() == [1.0, 0.0]


def test_scale_to_length_about_first_point():
    out = scale_to_length([[1.0, 1.0], [4.0, 5.0]], 10.0)
    np.testing.assert_allclose(out, [[1.0, 1.0], [7.0, 9.0]])
    assert path_length(out) == pytest.approx(10.0, rel=1e-15)


@pytest.mark.parametrize(
    ("call", "fragment"),
    [
        (lambda: path_length([[0.0, 0.0]]), "at least 2 points"),
        (lambda: path_length([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]), r"\(n, 2\)"),
        (lambda: path_length([[0.0, 0.0], [np.nan, 1.0]]), "finite"),
        (lambda: resample_path([[0.0, 0.0], [1.0, 0.0]], 1), "n"),
        (lambda: resample_path([[1.0, 1.0], [1.0, 1.0]], 5), "positive length"),
        (lambda: orient_like([[0.0, 0.0]], [[0.0, 0.0], [1.0, 1.0]]), "target"),
        (lambda: orient_like([[0.0, 0.0], [1.0, 1.0]], [[np.inf, 0.0], [1.0, 1.0]]), "current"),
        (lambda: nearest_path_index([[0.0, 0.0], [1.0, 0.0]], [1.0]), "point"),
        (lambda: path_tangent([[0.0, 0.0], [1.0, 0.0]], 2), "index"),
        (lambda: path_tangent([[0.0, 0.0], [0.0, 0.0]], 0), "positive length"),
        (lambda: scale_to_length([[0.0, 0.0], [1.0, 0.0]], 0.0), "length"),
    ],
)
def test_validation(call, fragment):
    with pytest.raises(InvalidInputError, match=fragment):
        call()
