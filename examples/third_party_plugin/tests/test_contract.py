"""The plugin's own tests: manipipe's contract-test kit plus one behaviour test."""

import numpy as np
from manipipe_farthest_cell.policy import FarthestCellPolicy

from manipipe.core.spaces import DiscreteSpace
from manipipe.core.testing import parametrize_with_checks
from manipipe.core.types import State

SPACE = DiscreteSpace.grid(10, 16)


@parametrize_with_checks([FarthestCellPolicy(action_space=SPACE), FarthestCellPolicy({"explore_probability": 0.3},
                                                                                      action_space=SPACE)])
def test_contract(component, check):
    check(component)


def test_picks_the_free_cell_farthest_from_the_target():
    grid = np.zeros((10, 16), dtype=np.uint8)
    grid[5, 0:4] = 3  # on target
    grid[5, 4] = 2  # free, next to the target
    grid[5, 12] = 2  # free, far from it
    policy = FarthestCellPolicy(action_space=SPACE)
    action = policy.act(State(values=grid), rng=np.random.default_rng(0), explore=False)
    assert SPACE.unravel(action) == (5, 12)
