"""Environment state, overlap score and shaped reward (paper Sec. V-D and V-E.2)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from manipipe.core.errors import InvalidInputError

__all__ = [
    "CELL_BACKGROUND",
    "CELL_CURRENT_ONLY",
    "CELL_OVERLAP",
    "CELL_TARGET_ONLY",
    "DEFAULT_REWARD_GAIN",
    "combine_state",
    "is_void_grasp",
    "overlap_score",
    "reshaping_reward",
]

CELL_BACKGROUND = 0
"""s = 0: neither the current nor the target shape occupies the cell (Eq. 2)."""
CELL_TARGET_ONLY = 1
"""s = 1: only the target shape occupies the cell."""
CELL_CURRENT_ONLY = 2
"""s = 2: only the current shape occupies the cell."""
CELL_OVERLAP = 3
"""s = 3: both shapes occupy the cell."""

DEFAULT_REWARD_GAIN = 10.0
"""The gain k of Eq. 3 used in the paper."""


def _binary_grid(name: str, grid: ArrayLike) -> NDArray[np.uint8]:
    arr = np.asarray(grid)
    if arr.ndim != 2:
        raise InvalidInputError(f"{name}: expected a 2-D grid, got shape {arr.shape}")
    if arr.dtype.kind not in "biuf" or not np.all((arr == 0) | (arr == 1)):
        raise InvalidInputError(f"{name}: expected a grid of 0 and 1 values")
    return arr.astype(np.uint8)


def _state(name: str, state: ArrayLike) -> NDArray[np.uint8]:
    arr = np.asarray(state)
    if arr.ndim != 2:
        raise InvalidInputError(f"{name}: expected a 2-D state grid, got shape {arr.shape}")
    if arr.dtype.kind not in "biuf" or not np.all(np.isin(arr, (0, 1, 2, 3))):
        raise InvalidInputError(f"{name}: expected a state grid with values in {{0, 1, 2, 3}}")
    return arr.astype(np.uint8)


def combine_state(current_grid: ArrayLike, target_grid: ArrayLike) -> NDArray[np.uint8]:
    """Eq. 1: the state ``s = 2 M_g_t + M_g*`` of a current and a target spatial grid.

    Returns:
        uint8 grid with values in {0, 1, 2, 3} (see the ``CELL_*`` constants).

    Raises:
        InvalidInputError: When the grids are not 0/1 2-D arrays of the same shape.
    """
    cur = _binary_grid("current_grid", current_grid)
    tgt = _binary_grid("target_grid", target_grid)
    if cur.shape != tgt.shape:
        raise InvalidInputError(f"target_grid: expected the shape of current_grid {cur.shape}, got {tgt.shape}")
    return (2 * cur + tgt).astype(np.uint8)


def overlap_score(s: ArrayLike) -> float:
    """Overlap score ``rho(s) = n(s == 3) / n(s != 0)``.

    When no cell is occupied (``n(s != 0) == 0``) the score is defined as 0.0: there is
    nothing overlapped.
    """
    state = _state("s", s)
    occupied = int(np.count_nonzero(state))
    if occupied == 0:
        return 0.0
    return int(np.count_nonzero(state == CELL_OVERLAP)) / occupied


def _cell(cell: Sequence[int], shape: tuple[int, ...]) -> tuple[int, int]:
    try:
        i, j = cell
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"cell: expected a pair (i, j) of integers, got {cell!r}") from exc
    for value in (i, j):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise InvalidInputError(f"cell: expected a pair (i, j) of integers, got {cell!r}")
    if not (0 <= int(i) < shape[0] and 0 <= int(j) < shape[1]):
        raise InvalidInputError(f"cell: expected (i, j) inside the grid of shape {shape}, got {cell!r}")
    return int(i), int(j)


def is_void_grasp(s: ArrayLike, cell: Sequence[int]) -> bool:
    """True when grasping ``cell`` hits no part of the current shape (``s[i, j]`` in {0, 1})."""
    state = _state("s", s)
    i, j = _cell(cell, state.shape)
    return int(state[i, j]) in (CELL_BACKGROUND, CELL_TARGET_ONLY)


def reshaping_reward(
    s_t: ArrayLike, cell: Sequence[int], s_next: ArrayLike, *, k: float = DEFAULT_REWARD_GAIN
) -> float:
    """Shaped reward r(a_t, s_t, s_t+1) of grasping ``cell`` (Eq. 3).

    * 0 for a void grasp (``s_t[cell]`` in {0, 1});
    * ``k * (1 + (rho' - rho) / (1 - rho))`` when the overlap score increases
      (``rho = overlap_score(s_t)``, ``rho' = overlap_score(s_next)``);
    * ``k / 2`` when ``rho' - rho <= 0``.

    Raises:
        InvalidInputError: On bad states, mismatched shapes, a cell outside the grid or a bad k.
    """
    state = _state("s_t", s_t)
    nxt = _state("s_next", s_next)
    if nxt.shape != state.shape:
        raise InvalidInputError(f"s_next: expected the shape of s_t {state.shape}, got {nxt.shape}")
    if isinstance(k, bool) or not isinstance(k, numbers.Real) or not math.isfinite(float(k)):
        raise InvalidInputError(f"k: expected a finite number, got {k!r}")
    gain = float(k)
    if is_void_grasp(state, cell):
        return 0.0
    rho = overlap_score(state)
    rho_next = overlap_score(nxt)
    delta = rho_next - rho
    if delta <= 0.0:
        return gain / 2.0
    # delta > 0 implies rho < 1, so the denominator is positive.
    return gain * (1.0 + delta / (1.0 - rho))
