"""Direct tests of the shared input validators in manipipe.core.validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from manipipe.core.errors import InvalidInputError
from manipipe.core.validation import binary_mask, finite_array, finite_float, integer, rigid_transform


def message_of(call) -> str:
    with pytest.raises(InvalidInputError) as info:
        call()
    text = str(info.value)
    assert "\n" not in text
    return text


# --- integer ----------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [0, 7, -3, np.int64(5), np.uint8(2)])
def test_integer_accepts_integrals_and_returns_plain_int(value):
    out = integer("x", value)
    assert out == int(value)
    assert type(out) is int


@pytest.mark.parametrize("value", [True, False, 1.0, 2.5, "3", None, np.float64(1.0)])
def test_integer_refuses_non_integers(value):
    assert message_of(lambda: integer("x", value)) == f"x: expected an integer, got {value!r}"


def test_integer_bounds_and_messages():
    assert integer("n", 2, minimum=2) == 2
    assert integer("k", 4, minimum=0, below=5) == 4
    assert integer("k", -9, below=5) == -9
    assert message_of(lambda: integer("n", 1, minimum=2)) == "n: expected an integer >= 2, got 1"
    assert message_of(lambda: integer("k", 5, minimum=0, below=5)) == "k: expected an integer in [0, 5), got 5"
    assert message_of(lambda: integer("k", -1, minimum=0, below=5)) == "k: expected an integer in [0, 5), got -1"
    assert message_of(lambda: integer("k", 5, below=5)) == "k: expected an integer < 5, got 5"
    assert message_of(lambda: integer("w", True, minimum=1)) == "w: expected an integer >= 1, got True"


# --- finite_float -----------------------------------------------------------------------------


@pytest.mark.parametrize("value", [0, -1.5, 3, np.float32(0.25), np.int64(4)])
def test_finite_float_accepts_reals_and_returns_plain_float(value):
    out = finite_float("x", value)
    assert out == float(value)
    assert type(out) is float


@pytest.mark.parametrize("value", [True, "1.0", None, float("nan"), float("inf"), -math.inf, 1j])
def test_finite_float_refuses_non_finite_and_non_numbers(value):
    assert message_of(lambda: finite_float("x", value)) == f"x: expected a finite number, got {value!r}"


def test_finite_float_positive_and_minimum():
    assert finite_float("length", 0.5, positive=True) == 0.5
    assert finite_float("margin", 0, minimum=0.0) == 0.0
    for bad in (0.0, -1.0, float("nan")):
        text = message_of(lambda bad=bad: finite_float("length", bad, positive=True))
        assert text == f"length: expected a positive finite number, got {bad!r}"
    assert message_of(lambda: finite_float("margin", -0.1, minimum=0.0)) == (
        "margin: expected a finite number >= 0, got -0.1"
    )
    assert message_of(lambda: finite_float("t", 1.0, positive=True, minimum=2.5)) == (
        "t: expected a positive finite number >= 2.5, got 1.0"
    )


# --- finite_array -----------------------------------------------------------------------------


def test_finite_array_returns_a_new_float64_array():
    src = np.array([[1.0, 2.0], [3.0, 4.0]])
    out = finite_array("points", src)
    assert out.dtype == np.float64
    assert out.shape == (2, 2)
    assert out is not src and not np.shares_memory(out, src)
    np.testing.assert_array_equal(finite_array("points", [[1, 2], [3, 4]]), src)


def test_finite_array_fixed_and_free_axes():
    assert finite_array("eye", (1, 2, 3), shape=(3,)).shape == (3,)
    assert finite_array("p", np.zeros((0, 3)), shape=("N", 3)).shape == (0, 3)
    assert finite_array("p", np.zeros((2, 5, 4)), shape=(None, None, 4)).shape == (2, 5, 4)


def test_finite_array_shape_messages():
    assert message_of(lambda: finite_array("points", [[0.0, 0.0, 0.0]])) == (
        "points: expected an array of shape (n, 2), got shape (1, 3)"
    )
    assert message_of(lambda: finite_array("pixels", [1.0, 2.0], shape=("N", 2))) == (
        "pixels: expected an array of shape (N, 2), got shape (2,)"
    )
    assert message_of(lambda: finite_array("eye", (0.0, 0.0), shape=(3,))) == (
        "eye: expected an array of shape (3,), got shape (2,)"
    )


def test_finite_array_min_rows_and_finite_values():
    assert finite_array("path", [[0, 0], [1, 1]], min_rows=2).shape == (2, 2)
    assert message_of(lambda: finite_array("path", [[0.0, 0.0]], min_rows=2)) == (
        "path: expected at least 2 points, got 1"
    )
    assert message_of(lambda: finite_array("path", [[0.0, np.nan], [1.0, 1.0]])) == (
        "path: expected finite values, found NaN or infinity"
    )
    assert message_of(lambda: finite_array("v", [np.inf], shape=(1,))).startswith("v: expected finite values")


@pytest.mark.parametrize("value", [[[0.0, 0.0], [1.0]], [["a", "b"]], object(), [1j, 2j]])
def test_finite_array_refuses_non_numeric_input(value):
    assert message_of(lambda: finite_array("points", value)) == (
        "points: expected an array of shape (n, 2) of finite numbers"
    )


# --- binary_mask ------------------------------------------------------------------------------


def test_binary_mask_converts_non_zero_to_true():
    out = binary_mask("mask", np.array([[0, 2], [-1, 0]]))
    assert out.dtype == np.bool_
    np.testing.assert_array_equal(out, [[False, True], [True, False]])
    floats = np.array([[0.0, 0.5]])
    assert binary_mask("mask", floats).tolist() == [[False, True]]
    src = np.ones((2, 2), dtype=bool)
    assert not np.shares_memory(binary_mask("mask", src), src)


def test_binary_mask_messages():
    assert message_of(lambda: binary_mask("mask", np.zeros(4))) == (
        "mask: expected a 2-D (height, width) array, got shape (4,)"
    )
    assert message_of(lambda: binary_mask("m", np.array([["a"]]))).startswith(
        "m: expected a bool or numeric array, got dtype"
    )
    assert message_of(lambda: binary_mask("target_mask", np.full((2, 2), np.nan))) == (
        "target_mask: expected finite values, found NaN or infinity"
    )
    assert message_of(lambda: binary_mask("mask", [[0, 1], [1]])).startswith("mask: expected a 2-D")


# --- rigid_transform --------------------------------------------------------------------------


def test_rigid_transform_accepts_a_pose_and_returns_a_read_only_copy():
    pose = np.eye(4)
    pose[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    pose[:3, 3] = (1.0, 2.0, 3.0)
    pose[3] = (1e-9, 0.0, 0.0, 1.0)
    out = rigid_transform("pose", pose)
    assert out.flags.writeable is False
    assert not np.shares_memory(out, pose)
    np.testing.assert_array_equal(out[3], [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_array_equal(out[:3], pose[:3])


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("abc", "pose: expected a 4x4 array of finite numbers"),
        (np.eye(3), "pose: expected a 4x4 array, got shape (3, 3)"),
        (np.full((4, 4), np.nan), "pose: expected finite values, found NaN or infinity"),
        (np.diag([1.0, 1.0, 1.0, 2.0]), "pose: expected last row [0, 0, 0, 1], got [0.0, 0.0, 0.0, 2.0]"),
        (
            np.diag([1.0, 1.0, -1.0, 1.0]),
            "pose: expected a rotation (orthonormal, det +1) in the upper-left 3x3 block",
        ),
        (np.diag([2.0, 1.0, 1.0, 1.0]), "pose: expected a rotation (orthonormal, det +1) in the upper-left 3x3 block"),
    ],
)
def test_rigid_transform_messages(value, message):
    assert message_of(lambda: rigid_transform("pose", value)) == message


def test_rigid_transform_tolerance():
    pose = np.eye(4)
    pose[0, 0] = 1.0 + 1e-4
    with pytest.raises(InvalidInputError, match="rotation"):
        rigid_transform("pose", pose)
    assert rigid_transform("pose", pose, tol=1e-3)[0, 0] == pytest.approx(1.0 + 1e-4)
