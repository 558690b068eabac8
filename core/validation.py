"""Shared validators for numeric inputs: integers, finite floats, float arrays, masks and poses.

Every validator takes the argument's ``name`` first and raises
:class:`~manipipe.core.errors.InvalidInputError` with a one-line message that starts with
``"{name}: expected ..."``, so a user can tell which argument was wrong and what is valid.
Booleans are refused wherever a number is expected.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InvalidInputError

__all__ = ["binary_mask", "finite_array", "finite_float", "integer", "rigid_transform"]

ROTATION_TOL = 1e-6
"""Default absolute tolerance of :func:`rigid_transform` on orthonormality and the last row."""


def integer(name: str, value: object, *, minimum: int | None = None, below: int | None = None) -> int:
    """Check that ``value`` is an integer (not a bool) within optional bounds.

    Args:
        name: Argument name, used as the prefix of the error message.
        value: The value to check; any :class:`numbers.Integral` except ``bool``.
        minimum: Smallest valid value (inclusive), or None for no lower bound.
        below: Exclusive upper bound (``value < below``), or None for no upper bound.

    Returns:
        ``value`` as a plain ``int``.

    Raises:
        InvalidInputError: When ``value`` is not an integer or lies outside the bounds.
    """
    if not isinstance(value, bool) and isinstance(value, numbers.Integral):
        out = int(value)
        if (minimum is None or out >= minimum) and (below is None or out < below):
            return out
    if minimum is not None and below is not None:
        wanted = f"an integer in [{minimum}, {below})"
    elif minimum is not None:
        wanted = f"an integer >= {minimum}"
    elif below is not None:
        wanted = f"an integer < {below}"
    else:
        wanted = "an integer"
    raise InvalidInputError(f"{name}: expected {wanted}, got {value!r}")


def finite_float(name: str, value: object, *, positive: bool = False, minimum: float | None = None) -> float:
    """Check that ``value`` is a finite real number (not a bool), optionally bounded below.

    Args:
        name: Argument name, used as the prefix of the error message.
        value: The value to check; any :class:`numbers.Real` except ``bool``.
        positive: Require ``value > 0``.
        minimum: Smallest valid value (inclusive), or None for no lower bound.

    Returns:
        ``value`` as a plain ``float``.

    Raises:
        InvalidInputError: When ``value`` is not a number, is NaN or infinite, or is out of bounds.
    """
    if not isinstance(value, bool) and isinstance(value, numbers.Real):
        out = float(value)
        if math.isfinite(out) and (not positive or out > 0.0) and (minimum is None or out >= minimum):
            return out
    wanted = "a positive finite number" if positive else "a finite number"
    if minimum is not None:
        wanted += f" >= {minimum:g}"
    raise InvalidInputError(f"{name}: expected {wanted}, got {value!r}")


def _float_array(name: str, value: ArrayLike, expected: str) -> NDArray[np.float64]:
    try:
        return np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name}: expected {expected}") from exc


def _require_finite(name: str, arr: NDArray[np.float64]) -> None:
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name}: expected finite values, found NaN or infinity")


def _shape_text(shape: Sequence[int | str | None]) -> str:
    axes = ["n" if size is None else str(size) for size in shape]
    return f"({axes[0]},)" if len(axes) == 1 else f"({', '.join(axes)})"


def finite_array(
    name: str,
    value: ArrayLike,
    *,
    shape: Sequence[int | str | None] = (None, 2),
    min_rows: int | None = None,
) -> NDArray[np.float64]:
    """Convert ``value`` to a new float64 array of a given shape with only finite values.

    Args:
        name: Argument name, used as the prefix of the error message.
        value: Anything :func:`numpy.array` converts to float64.
        shape: Expected shape, one entry per axis: an ``int`` fixes that axis's size; ``None``
            or a label string leaves it free (the label names the axis in messages, e.g.
            ``("N", 3)`` reads ``(N, 3)``; ``None`` reads ``n``).
        min_rows: Smallest valid size of the first axis, or None; messages call its rows
            points (e.g. ``min_rows=2`` for a path with both end points).

    Returns:
        A new float64 array (never a view of ``value``), safe to modify.

    Raises:
        InvalidInputError: When ``value`` is not numeric, has another shape, too few rows, or
            holds NaN or infinity.
    """
    text = _shape_text(shape)
    arr = _float_array(name, value, f"an array of shape {text} of finite numbers")
    if arr.ndim != len(shape) or any(
        isinstance(size, int) and arr.shape[axis] != size for axis, size in enumerate(shape)
    ):
        raise InvalidInputError(f"{name}: expected an array of shape {text}, got shape {arr.shape}")
    if min_rows is not None and arr.shape[0] < min_rows:
        raise InvalidInputError(f"{name}: expected at least {min_rows} points, got {arr.shape[0]}")
    _require_finite(name, arr)
    return arr


def binary_mask(name: str, value: ArrayLike) -> NDArray[np.bool_]:
    """Convert a 2-D bool or numeric mask to a new bool array (every non-zero pixel is True).

    Args:
        name: Argument name, used as the prefix of the error message.
        value: A (height, width) array of bools, integers or finite floats.

    Returns:
        A new (height, width) bool array, ``value != 0``.

    Raises:
        InvalidInputError: When ``value`` is not 2-D, not bool or numeric, or holds NaN or infinity.
    """
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name}: expected a 2-D (height, width) array") from exc
    if arr.ndim != 2:
        raise InvalidInputError(f"{name}: expected a 2-D (height, width) array, got shape {arr.shape}")
    if arr.dtype.kind not in "biuf":
        raise InvalidInputError(f"{name}: expected a bool or numeric array, got dtype {arr.dtype}")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name}: expected finite values, found NaN or infinity")
    return np.asarray(arr != 0, dtype=np.bool_)


def rigid_transform(name: str, value: ArrayLike, *, tol: float = ROTATION_TOL) -> NDArray[np.float64]:
    """Check a 4x4 homogeneous rigid transform (rotation and translation).

    Args:
        name: Argument name, used as the prefix of the error message.
        value: A 4x4 array of finite numbers.
        tol: Absolute tolerance on the last row ``[0, 0, 0, 1]`` and on ``R^T R = I``.

    Returns:
        A new read-only float64 4x4 array whose last row is exactly ``[0, 0, 0, 1]``.

    Raises:
        InvalidInputError: On a bad shape, non-finite values, a bad last row, or an upper-left
            3x3 block that is not a rotation (orthonormal with determinant +1).
    """
    arr = _float_array(name, value, "a 4x4 array of finite numbers")
    if arr.shape != (4, 4):
        raise InvalidInputError(f"{name}: expected a 4x4 array, got shape {arr.shape}")
    _require_finite(name, arr)
    if not np.allclose(arr[3], [0.0, 0.0, 0.0, 1.0], atol=tol, rtol=0.0):
        raise InvalidInputError(f"{name}: expected last row [0, 0, 0, 1], got {arr[3].tolist()}")
    rot = arr[:3, :3]
    if not np.allclose(rot.T @ rot, np.eye(3), atol=tol, rtol=0.0) or np.linalg.det(rot) <= 0:
        raise InvalidInputError(f"{name}: expected a rotation (orthonormal, det +1) in the upper-left 3x3 block")
    arr[3] = (0.0, 0.0, 0.0, 1.0)
    arr.setflags(write=False)
    return arr
