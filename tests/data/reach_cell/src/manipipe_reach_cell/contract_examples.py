"""Inputs of the reach-cell domain for manipipe's contract-test kit (the components' ``contract_examples(rng)``).

The scene is the task's own (a 64x40 overhead camera over a table, the 4x6 grid over its view),
with the gripper's configuration in the ground truth as the MuJoCo backend reports it. Imported
only by the ``contract_examples`` classmethods, so the components never import the kit.
"""

from __future__ import annotations

import numpy as np

from manipipe.core.testing import ContractExamples
from manipipe.core.types import CameraImage, GroundTruth, Observation

from .cells import CellGrid, CellPairState, TargetCell
from .config import ReachCellConfig
from .perception import GripperCellPerception
from .representation import CellPairRepresentation
from .task import ReachCellTask

__all__ = ["reach_cell_examples"]

HOVER_HEIGHT = 0.03
"""Height (m) above the surface of the example gripper."""


def _observation(image: CameraImage, gripper: tuple[float, float, float, float] | None) -> Observation:
    """An observation of ``image`` whose ground truth holds the gripper's ``(x, y, z, yaw)`` (none when None)."""
    extras = {} if gripper is None else {"gripper": np.array(gripper, dtype=np.float64), "attached": None}
    return Observation(images={"top": image}, ground_truth=GroundTruth(extras=extras), table_height=0.0)


def reach_cell_examples(rng: np.random.Generator) -> ContractExamples:
    """The reach-cell examples: a gripper over a random cell, a random target cell and states of three kinds.

    Args:
        rng: Draws the gripper's and the target's cells.

    Returns:
        The observation with the gripper over the grid (and a blank one without its configuration), its
        percept, a target cell, three states (gripper parked off the grid, over another cell, over the
        target) with one grasp each, and the four-move action space.
    """
    task = ReachCellTask()
    description = task.scene_description(seed=0)
    camera = description.camera_model()
    config = ReachCellConfig()
    grid = CellGrid.over(description.workspace(), rows=config.rows, cols=config.cols,
                         surface_height=description.surface.height)
    image = CameraImage(rgb=np.full((camera.height, camera.width, 3), 230, dtype=np.uint8), camera=camera)
    robot_cell, target_cell = (grid.cell(int(i)) for i in rng.choice(grid.size, size=2, replace=False))
    goal = TargetCell(name="contract_target", cell=target_cell, grid=grid)

    def over(cell: tuple[int, int]) -> Observation:
        x, y = grid.centre(cell)
        return _observation(image, (float(x), float(y), grid.surface_height + HOVER_HEIGHT, 0.0))

    parked = _observation(image, (float(np.mean([grid.x_min, grid.x_max])), grid.y_max + 0.2, 0.15, 0.0))
    observation = over(robot_cell)
    perception, representation = GripperCellPerception(), CellPairRepresentation()
    states: list[CellPairState] = []
    for scene in (parked, observation, over(target_cell)):
        percept = perception.perceive(scene, rng=rng)
        state = representation.represent(percept, goal=goal, observation=scene)
        assert isinstance(state, CellPairState)
        states.append(state)
    grasps = []
    for state in states:
        assert state.valid_actions is not None
        valid = np.flatnonzero(state.valid_actions)
        grasps.append(representation.grasp_target(state, int(valid[rng.integers(valid.size)])))
    return ContractExamples(
        observation=observation, blank_observation=_observation(image, None),
        percept=perception.perceive(observation, rng=rng),
        goal=goal,  # type: ignore[arg-type]  # the kit types it as a ShapeGoal; any Goal is what represent() takes
        states=tuple(states), action_space=representation.action_space, grasps=tuple(grasps))
