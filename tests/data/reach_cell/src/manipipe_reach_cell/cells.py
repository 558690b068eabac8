"""The cell grid over the table, the target-cell goal and the decision state the task and representation share.

Cells are numbered like the camera image they cover: row 0 along the far (+y) edge of the view, which
is the image's top, column 0 along its left (-x) edge; a cell's index is ``row * cols + col``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from manipipe.core.camera import CameraModel
from manipipe.core.errors import InvalidInputError
from manipipe.core.types import FloatArray, Goal, State

__all__ = ["MOVES", "MOVE_NAMES", "Cell", "CellGrid", "CellPairState", "TargetCell"]

Cell = tuple[int, int]
"""A cell as ``(row, col)``."""

MOVES: tuple[Cell, ...] = ((-1, 0), (1, 0), (0, -1), (0, 1))
"""The four moves, by action number, as ``(row step, column step)``."""

MOVE_NAMES: tuple[str, ...] = ("up", "down", "left", "right")
"""What each move of :data:`MOVES` does in the camera image (up: towards +y, right: towards +x)."""


@dataclass(frozen=True, kw_only=True)
class CellGrid:
    """A ``rows x cols`` grid over the rectangle ``[x_min, x_max] x [y_min, y_max]`` of the surface at z*.

    Attributes:
        rows: Number of rows (along y).
        cols: Number of columns (along x).
        x_min: Left edge of the gridded rectangle (m).
        x_max: Right edge (m).
        y_min: Near (image bottom) edge (m).
        y_max: Far (image top) edge (m).
        surface_height: z* (m), the height of the surface the grid lies on.
    """

    rows: int
    cols: int
    x_min: float
    x_max: float
    y_min: float
    y_max: float
    surface_height: float = 0.0

    def __post_init__(self) -> None:
        if self.rows < 1 or self.cols < 1:
            raise InvalidInputError(f"a cell grid needs at least one row and column, got {self.rows} x {self.cols}")
        bounds = (self.x_min, self.x_max, self.y_min, self.y_max, self.surface_height)
        if not all(np.isfinite(bounds)) or self.x_max <= self.x_min or self.y_max <= self.y_min:
            raise InvalidInputError(f"a cell grid needs a finite, non-empty rectangle, got x [{self.x_min}, "
                                    f"{self.x_max}], y [{self.y_min}, {self.y_max}]")

    @classmethod
    def over(cls, workspace: tuple[float, float, float, float], *, rows: int, cols: int,
             surface_height: float) -> CellGrid:
        """The grid over ``workspace`` ``(x_min, x_max, y_min, y_max)``, e.g. a scene's area in view."""
        x_min, x_max, y_min, y_max = (float(v) for v in workspace)
        return cls(rows=rows, cols=cols, x_min=x_min, x_max=x_max, y_min=y_min, y_max=y_max,
                   surface_height=float(surface_height))

    @property
    def size(self) -> int:
        """Number of cells."""
        return self.rows * self.cols

    @property
    def largest_distance(self) -> int:
        """The most moves between two cells (opposite corners)."""
        return self.rows - 1 + self.cols - 1

    @property
    def cell_size(self) -> tuple[float, float]:
        """Width (x) and height (y) of one cell (m)."""
        return (self.x_max - self.x_min) / self.cols, (self.y_max - self.y_min) / self.rows

    def contains_cell(self, cell: Cell) -> bool:
        """Whether ``cell`` is on the grid."""
        return 0 <= cell[0] < self.rows and 0 <= cell[1] < self.cols

    def contains_point(self, x: float, y: float) -> bool:
        """Whether the surface point ``(x, y)`` lies over the grid (edges included)."""
        return self.x_min <= x <= self.x_max and self.y_min <= y <= self.y_max

    def clamp(self, cell: Cell) -> Cell:
        """The grid cell nearest ``cell`` (``cell`` itself when it is on the grid)."""
        return min(max(cell[0], 0), self.rows - 1), min(max(cell[1], 0), self.cols - 1)

    def nearest_cell(self, x: float, y: float) -> Cell:
        """The cell under the surface point ``(x, y)``, or the grid cell nearest it when it lies outside."""
        width, height = self.cell_size
        row = int(np.floor((self.y_max - y) / height))
        col = int(np.floor((x - self.x_min) / width))
        return self.clamp((row, col))

    def centre(self, cell: Cell) -> FloatArray:
        """The ``(x, y)`` centre of ``cell`` (m)."""
        width, height = self.cell_size
        return np.array([self.x_min + (cell[1] + 0.5) * width, self.y_max - (cell[0] + 0.5) * height])

    def index(self, cell: Cell) -> int:
        """The row-major index of ``cell``."""
        return cell[0] * self.cols + cell[1]

    def cell(self, index: int) -> Cell:
        """The cell of row-major ``index``."""
        if not 0 <= index < self.size:
            raise InvalidInputError(f"cell index {index} is outside the {self.rows} x {self.cols} grid")
        return divmod(int(index), self.cols)

    @staticmethod
    def distance(a: Cell, b: Cell) -> int:
        """Moves between cells ``a`` and ``b`` (the Manhattan distance)."""
        return abs(a[0] - b[0]) + abs(a[1] - b[1])


@dataclass(frozen=True, kw_only=True)
class TargetCell(Goal):
    """Reach ``cell`` of ``grid`` with the gripper.

    Attributes:
        cell: The target ``(row, col)``.
        grid: The grid the cell belongs to (over the scene's surface in view).
    """

    cell: Cell
    grid: CellGrid

    def __post_init__(self) -> None:
        if not self.grid.contains_cell(self.cell):
            raise InvalidInputError(f"target cell {self.cell} is outside the {self.grid.rows} x {self.grid.cols} "
                                    "grid")


@dataclass(frozen=True, kw_only=True)
class CellPairState(State):
    """A decision state of the reach-cell task: where the gripper is and where it should be, on one grid.

    ``values`` (what a learner sees) is the representation's encoding; the fields below are for the
    task, the representation's grasp targets and reports.

    Attributes:
        grid: The grid of the goal.
        target_cell: The goal's cell.
        robot_cell: The gripper's cell, or the grid cell nearest it when it is off the grid; None when
            the gripper was not perceived.
        on_grid: Whether the gripper is over the grid (at a reset it parks outside the camera's view).
        camera: The camera that sees the grid, for pixel coordinates (None without one).
    """

    grid: CellGrid
    target_cell: Cell
    robot_cell: Cell | None = None
    on_grid: bool = False
    camera: CameraModel | None = None

    @property
    def perceived(self) -> bool:
        """Whether the gripper's position is known."""
        return self.robot_cell is not None

    @property
    def reached(self) -> bool:
        """Whether the gripper is over the target cell."""
        return self.on_grid and self.robot_cell == self.target_cell

    @property
    def moves_needed(self) -> int | None:
        """The fewest moves that bring the gripper over the target cell (None when it was not perceived).

        Off the grid the first move enters it (at the cell next to the nearest one, or the nearest
        itself for a move outwards), so it is at least one move.
        """
        if self.robot_cell is None:
            return None
        distance = CellGrid.distance(self.robot_cell, self.target_cell)
        return distance if self.on_grid else max(1, distance)
