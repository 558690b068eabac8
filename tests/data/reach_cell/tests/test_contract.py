"""The reach-cell distribution's own tests: manipipe's contract-test kit on its four components, and behaviour."""

import numpy as np
import pytest
from manipipe_reach_cell.cells import CellGrid, CellPairState, TargetCell
from manipipe_reach_cell.perception import GripperCellPerception
from manipipe_reach_cell.release import StayRelease
from manipipe_reach_cell.representation import CellPairRepresentation
from manipipe_reach_cell.task import ReachCellTask

from manipipe.core.testing import check_component, parametrize_with_checks
from manipipe.core.types import GroundTruth, Observation, Percept

COMPONENTS = [
    GripperCellPerception(),
    CellPairRepresentation(),
    CellPairRepresentation({"offset_clip": 3, "hover_height": 0.05}),
    StayRelease(),
    ReachCellTask(),
    ReachCellTask({"rows": 2, "cols": 3, "targets": 10}),
]
GRID = CellGrid(rows=4, cols=6, x_min=-0.6, x_max=0.6, y_min=-0.4, y_max=0.4)


@parametrize_with_checks(COMPONENTS)
def test_contract(component, check):
    check(component)


@pytest.mark.filterwarnings("ignore::manipipe.core.testing.ContractSkipWarning")  # the perception reads no image
@pytest.mark.parametrize("component", COMPONENTS, ids=lambda c: f"{c.role}:{type(c).__name__}")
def test_check_component_passes(component):
    check_component(component)


def _state_at(x, y, target, representation=None):
    representation = representation or CellPairRepresentation()
    observation = Observation(ground_truth=GroundTruth(extras={"gripper": np.array([x, y, 0.03, 0.0])}))
    percept = GripperCellPerception().perceive(observation, rng=np.random.default_rng(0))
    goal = TargetCell(name="t", cell=target, grid=GRID)
    return representation.represent(percept, goal=goal, observation=observation)


def test_grid_numbers_cells_like_the_image():
    assert GRID.nearest_cell(-0.59, 0.39) == (0, 0)  # far-left corner: image top-left
    assert GRID.nearest_cell(0.59, -0.39) == (3, 5)
    assert GRID.nearest_cell(0.0, 2.0) == (0, 3)  # off the grid: the nearest cell
    np.testing.assert_allclose(GRID.centre((0, 0)), [-0.5, 0.3])


def test_state_is_the_clipped_offset_and_moves_go_to_neighbour_centres():
    representation = CellPairRepresentation()
    state = _state_at(-0.5, 0.3, (2, 4), representation)  # over (0, 0)
    assert isinstance(state, CellPairState) and state.on_grid and state.robot_cell == (0, 0)
    assert state.values.tolist() == [1, 1]
    assert state.valid_actions.tolist() == [False, True, False, True]  # up and left leave the grid
    down = representation.grasp_target(state, 1)
    assert down.cell == (1, 0) and not down.void
    np.testing.assert_allclose(down.world, [-0.5, 0.1, 0.03])
    up = representation.grasp_target(state, 0)
    assert up.void and up.cell == (0, 0)


def test_off_the_grid_every_move_enters_it():
    state = _state_at(0.0, 0.8, (0, 3))  # parked beyond the far edge, nearest cell (0, 3)
    assert not state.on_grid and state.values.tolist() == [0, 0] and state.valid_actions.all()
    task = ReachCellTask()
    assert not task.is_success(state) and task.progress(state) < 1.0
    assert task.metrics(state=state, next_state=state) == {"distance_cells": 1.0}
    assert CellPairRepresentation().grasp_target(state, 0).cell == (0, 3)  # outwards: the nearest cell itself


def test_reward_and_success_over_the_target():
    task = ReachCellTask()
    before, after = _state_at(-0.5, 0.3, (0, 1)), _state_at(-0.3, 0.3, (0, 1))
    assert task.is_success(after) and task.progress(after) == 1.0
    assert task.reward(state=before, action=3, next_state=after) == 1.0
    assert task.reward(state=after, action=2, next_state=before) == -0.1
    assert task.is_truncated(step=12) and not task.is_truncated(step=11)


def test_nothing_perceived_is_a_result():
    percept = GripperCellPerception().perceive(Observation(), rng=np.random.default_rng(0))
    assert not percept.found and "gripper" in percept.reason
    state = CellPairRepresentation().represent(Percept(found=False, reason="none"),
                                               goal=TargetCell(name="t", cell=(1, 1), grid=GRID),
                                               observation=Observation())
    assert not state.valid_actions.any() and ReachCellTask().progress(state) == 0.0
