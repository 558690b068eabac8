"""The ``cell_pair`` representation: the gripper's cell and the target cell, as the offset between them."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces import ShapeRepresentation
from manipipe.core.spaces import DiscreteSpace, IntegerBoxSpace
from manipipe.core.types import Goal, GraspTarget, Observation, Percept, State

from .cells import MOVES, Cell, CellPairState, TargetCell
from .config import CellPairConfig

if TYPE_CHECKING:
    from manipipe.core.testing import ContractExamples

__all__ = ["CellPairRepresentation"]


class CellPairRepresentation(ShapeRepresentation):
    """State: the gripper's cell and the target's; actions: move one cell up, down, left or right.

    ``values`` is the ``(row, col)`` offset from the gripper's cell to the target cell, each clipped
    to ``[-offset_clip, offset_clip]`` (with the default 1, the direction to go: 9 states whatever
    the grid). Off the grid (the gripper parks outside the camera's view at a reset) the gripper's
    cell is the grid cell nearest it and every move enters the grid: at the neighbour of that cell,
    or at the cell itself for a move outwards. On the grid a move off its edge is void (the gripper
    stays, its grasp target is its own cell) and marked invalid in ``valid_actions``. The grasp
    target of a move is the centre of the cell it leads to, ``hover_height`` above the surface.
    Without a percept every move is void.
    """

    Config: ClassVar[type[CellPairConfig]] = CellPairConfig
    config: CellPairConfig

    @property
    def action_space(self) -> DiscreteSpace:
        """The four moves of :data:`~manipipe_reach_cell.cells.MOVES`: up, down, left, right."""
        return DiscreteSpace(len(MOVES))

    @property
    def state_space(self) -> IntegerBoxSpace:
        """The clipped ``(row, col)`` offset to the target cell."""
        clip = self.config.offset_clip
        return IntegerBoxSpace((2,), -clip, clip)

    def _represent(self, percept: Percept, *, goal: Goal, observation: Observation) -> State:
        if not isinstance(goal, TargetCell):
            raise InvalidInputError(f"{self.registry_name}: the goal must be a TargetCell (the reach_cell task's), "
                                    f"got {type(goal).__name__}")
        grid = goal.grid
        camera = next(iter(observation.images.values())).camera if observation.images else None
        position = _surface_position(percept)
        if position is None:
            return CellPairState(values=np.zeros(2, dtype=np.int64), valid_actions=np.zeros(len(MOVES), dtype=bool),
                                 grid=grid, target_cell=goal.cell, camera=camera)
        x, y = position
        robot_cell = grid.nearest_cell(x, y)
        on_grid = grid.contains_point(x, y)
        clip = self.config.offset_clip
        offset = np.clip(np.subtract(goal.cell, robot_cell), -clip, clip).astype(np.int64)
        valid = np.array([not on_grid or grid.contains_cell(_step(robot_cell, move)) for move in MOVES])
        return CellPairState(values=offset, valid_actions=valid, grid=grid, target_cell=goal.cell,
                             robot_cell=robot_cell, on_grid=on_grid, camera=camera)

    def _grasp_target(self, state: State, action: int) -> GraspTarget:
        if not isinstance(state, CellPairState):
            raise InvalidInputError(f"{self.registry_name}: grasp_target() needs a CellPairState (from its own "
                                    f"represent()), got {type(state).__name__}")
        if state.robot_cell is None:
            return GraspTarget(action=action, cell=(), void=True)
        grid = state.grid
        destination = _step(state.robot_cell, MOVES[action])
        void = state.on_grid and not grid.contains_cell(destination)
        cell = state.robot_cell if void else grid.clamp(destination)
        world = np.array([*grid.centre(cell), grid.surface_height + self.config.hover_height])
        pixel = None if state.camera is None else state.camera.project(world[None, :])[0]
        return GraspTarget(action=action, cell=cell, pixel=pixel, world=world, void=void)

    @classmethod
    def contract_examples(cls, rng: np.random.Generator) -> ContractExamples:
        """A gripper over the grid, a target cell and the percept of the gripper (see :mod:`.contract_examples`)."""
        from .contract_examples import reach_cell_examples

        return reach_cell_examples(rng)


def _step(cell: Cell, move: Cell) -> Cell:
    return cell[0] + move[0], cell[1] + move[1]


def _surface_position(percept: Percept) -> tuple[float, float] | None:
    """The gripper's ``(x, y)`` from a found percept's features, or None."""
    if not percept.found:
        return None
    x, y = percept.features.get("x"), percept.features.get("y")
    if not isinstance(x, int | float) or not isinstance(y, int | float) or not np.isfinite([x, y]).all():
        return None
    return float(x), float(y)
