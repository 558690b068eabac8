"""The ``farthest_cell`` grasp policy."""

from __future__ import annotations

import numpy as np

from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces import GraspPolicy
from manipipe.core.types import State
from manipipe.plugins.tasks.rope_reshape.dlo.state import CELL_CURRENT_ONLY, CELL_OVERLAP, CELL_TARGET_ONLY

from .config import FarthestCellConfig


class FarthestCellPolicy(GraspPolicy):
    """Grasp the current-only cell (s = 2) farthest, in cells, from every target cell (s in {1, 3}).

    With no current-only cell it grasps any rope cell; with no rope cell, any cell. Ties go to the
    lowest action number, so the policy is deterministic unless ``explore_probability`` > 0.
    """

    Config = FarthestCellConfig
    config: FarthestCellConfig

    def _act(self, state: State, *, rng: np.random.Generator, explore: bool) -> int:
        grid = state.values
        if self.action_space.shape is None or grid.shape != self.action_space.shape:
            raise InvalidInputError(f"{self.registry_name}: needs a grid state of shape {self.action_space.shape}")
        free = np.argwhere(grid == CELL_CURRENT_ONLY)
        rope = np.argwhere((grid == CELL_CURRENT_ONLY) | (grid == CELL_OVERLAP))
        if explore and self.config.explore_probability > 0 and rng.random() < self.config.explore_probability:
            pool = rope if len(rope) else np.argwhere(np.ones_like(grid, dtype=bool))
            return self.action_space.ravel(tuple(int(x) for x in pool[rng.integers(len(pool))]))
        candidates = free if len(free) else rope
        if len(candidates) == 0:
            return 0
        target = np.argwhere((grid == CELL_TARGET_ONLY) | (grid == CELL_OVERLAP))
        if len(target) == 0:
            best = candidates[0]
        else:
            distance = np.linalg.norm(candidates[:, None, :] - target[None, :, :], axis=2).min(axis=1)
            best = candidates[int(np.argmax(distance))]
        return self.action_space.ravel(tuple(int(x) for x in best))
