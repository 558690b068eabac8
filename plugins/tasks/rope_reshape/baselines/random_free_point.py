"""The ``random_free_point`` baseline: grasp a random point of the rope not overlapped with the target.

The module also holds the grid helpers the other heuristics share.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from manipipe.core.config import ComponentConfig
from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces.policy import GraspPolicy
from manipipe.core.spaces import DiscreteSpace
from manipipe.core.types import State

from ..config import RandomFreePointConfig
from ..dlo.state import CELL_CURRENT_ONLY, CELL_OVERLAP

if TYPE_CHECKING:
    from manipipe.core.testing.examples import ContractExamples

__all__ = ["RandomFreePointPolicy", "free_point_action", "grid_values"]


def grid_values(state: State, space: DiscreteSpace, *, owner: str) -> NDArray[Any]:
    """``state.values`` checked to be a 2-D grid of the action space's shape ``(rows, cols)``.

    Raises:
        InvalidInputError: When the space is not a 2-D grid or the values do not match it.
    """
    if space.shape is None or len(space.shape) != 2:
        raise InvalidInputError(
            f"{owner}: needs a grid action space (rows, cols), got one of shape {space.shape}"
        )
    values = np.asarray(state.values)
    if values.shape != space.shape:
        raise InvalidInputError(
            f"{owner}: state.values has shape {values.shape}, the action space grid is {space.shape}"
        )
    return values


def free_point_action(values: NDArray[Any], rng: np.random.Generator) -> int:
    """A uniformly random row-major cell with ``s == 2`` (current only); else ``s in {2, 3}``; else any."""
    flat = values.reshape(-1)
    for candidates in (flat == CELL_CURRENT_ONLY, (flat == CELL_CURRENT_ONLY) | (flat == CELL_OVERLAP)):
        cells = np.flatnonzero(candidates)
        if cells.size:
            return int(cells[rng.integers(cells.size)])
    return int(rng.integers(flat.size))


class RandomFreePointPolicy(GraspPolicy):
    """Uniform among the free cells, ``s == 2`` (rope there, target not).

    When no cell is free (the rope lies wholly on the target) it picks among the rope cells
    (``s in {2, 3}``), and on a grid without rope uniformly among all cells. ``state.values``
    must have the action space's grid shape.
    """

    Config: ClassVar[type[ComponentConfig]] = RandomFreePointConfig
    learns: ClassVar[bool] = False

    @classmethod
    def contract_examples(cls, rng: np.random.Generator) -> ContractExamples:
        """The rope examples the contract-test kit feeds this class (see :mod:`..contract_examples`)."""
        from ..contract_examples import rope_contract_examples

        return rope_contract_examples(rng)

    def _act(self, state: State, *, rng: np.random.Generator, explore: bool) -> int:
        values = grid_values(state, self.action_space, owner=self.registry_name)
        return free_point_action(values, rng)
