"""Action spaces of decision components."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InvalidInputError


@dataclass(frozen=True)
class DiscreteSpace:
    """``n`` discrete actions ``0 .. n-1``, optionally laid out on a grid of ``shape``.

    For a grid representation the actions are the cells of the ``rows x cols`` grid, numbered in
    row-major order (``a = i * cols + j``), so ``shape == (rows, cols)``.
    """

    n: int
    shape: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if self.n < 1:
            raise InvalidInputError(f"a discrete space needs at least one action, got n={self.n}")
        if self.shape is not None and int(np.prod(self.shape)) != self.n:
            raise InvalidInputError(f"space shape {self.shape} does not hold n={self.n} actions")

    @classmethod
    def grid(cls, rows: int, cols: int) -> DiscreteSpace:
        """The space of grasp cells of a ``rows x cols`` grid."""
        return cls(rows * cols, (rows, cols))

    def contains(self, action: object) -> bool:
        """Whether ``action`` is an integer in ``[0, n)``."""
        return isinstance(action, int | np.integer) and not isinstance(action, bool) and 0 <= int(action) < self.n

    def check(self, action: object, *, owner: str) -> int:
        """Return ``action`` as an ``int`` or raise an error naming ``owner`` when it is out of range."""
        if not self.contains(action):
            raise InvalidInputError(f"{owner} returned action {action!r}, outside the action space [0, {self.n})")
        return int(action)  # type: ignore[call-overload,no-any-return]

    def unravel(self, action: int) -> tuple[int, ...]:
        """The grid coordinates of ``action`` (``(i, j)`` for a grid space)."""
        if self.shape is None:
            return (action,)
        return tuple(int(x) for x in np.unravel_index(action, self.shape))

    def ravel(self, cell: tuple[int, ...]) -> int:
        """The action number of grid coordinates ``cell``."""
        if self.shape is None:
            return int(cell[0])
        return int(np.ravel_multi_index(cell, self.shape))


@dataclass(frozen=True)
class IntegerBoxSpace:
    """Integer arrays of ``shape`` with every element in ``[low, high]`` (a state space).

    A grid state with values 0..3 lives in ``IntegerBoxSpace((rows, cols), 0, 3)``.
    """

    shape: tuple[int, ...]
    low: int
    high: int

    def contains(self, values: object) -> bool:
        """Whether ``values`` is an integer array of this shape with elements in range."""
        if not isinstance(values, np.ndarray) or values.shape != self.shape:
            return False
        if not np.issubdtype(values.dtype, np.integer):
            return False
        return bool(values.size == 0 or (values.min() >= self.low and values.max() <= self.high))

    def check(self, values: object, *, owner: str) -> None:
        """Raise an error naming ``owner`` unless ``values`` is in the space."""
        if not self.contains(values):
            described = (f"shape {values.shape}, dtype {values.dtype}" if isinstance(values, np.ndarray)
                         else type(values).__name__)
            raise InvalidInputError(
                f"{owner} produced a state outside its space (integers in [{self.low}, {self.high}] "
                f"of shape {self.shape}): got {described}"
            )
