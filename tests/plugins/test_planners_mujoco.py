"""The ``ik`` and ``ompl`` planners on the real MuJoCo Panda: a workcell with a wall before the table."""

from __future__ import annotations

import numpy as np
import pytest

from manipipe.core.types import PlanStatus, Pose
from manipipe.plugins.planners.ik.planner import IKPlanner
from manipipe.plugins.planners.ompl.planner import OMPLPlanner
from manipipe.plugins.simulators.mujoco.workcell import Box, MujocoWorkcell

DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # the tool frame of a top-down grasp
WALL = Box(name="wall", centre=(0.5, 0.0, 0.15), half=(0.02, 0.25, 0.15))
LEFT = np.array([0.4, -0.2, 0.2])
RIGHT = np.array([0.6, 0.2, 0.2])
DENSE = 0.002



@pytest.fixture
def cell():
    return MujocoWorkcell(obstacles=[WALL], objects=[("cube", (0.6, 0.2, 0.01))])


def _start(cell):
    q = cell.arm.inverse_kinematics(Pose(position=LEFT, quaternion=DOWN))
    assert q is not None and cell.arm.is_state_valid(q)
    return q


@pytest.mark.parametrize("name", ["RRTConnect", "PRM", "KPIECE1"])
def test_ompl_goes_round_the_wall_and_the_path_stays_clear_when_rechecked_densely(cell, name):
    arm = cell.arm
    start = _start(cell)
    goal = Pose(position=RIGHT, quaternion=DOWN)
    result = OMPLPlanner({"planner": name, "time_limit": 10.0}).plan(robot=arm, start=start, goal=goal)
    assert result.status is PlanStatus.SOLVED, result.message
    assert result.path is not None and np.allclose(result.path[0], start)
    assert arm.is_path_collision_free(result.path, resolution=DENSE)
    # the wall is in the way of the straight joint line
    assert not arm.is_path_collision_free(np.stack([start, result.path[-1]]), resolution=DENSE)
    executed = arm.execute_path(result.path)
    assert executed.success
    assert np.linalg.norm(arm.end_effector_pose().position - RIGHT) < 1e-3


def test_ompl_is_deterministic_for_a_seed(cell):
    start = _start(cell)
    goal = Pose(position=RIGHT, quaternion=DOWN)
    paths = [OMPLPlanner({"seed": 4}).plan(robot=cell.arm, start=start, goal=goal).path for _ in range(2)]
    assert paths[0] is not None and paths[1] is not None
    np.testing.assert_array_equal(paths[0], paths[1])


def test_goals_inside_the_wall_beyond_reach_and_a_start_in_the_table_fail_with_their_status(cell):
    arm = cell.arm
    start = _start(cell)
    for planner in (OMPLPlanner({"time_limit": 2.0}), IKPlanner()):
        inside = planner.plan(robot=arm, start=start, goal=Pose(position=np.array([0.5, 0.0, 0.12]), quaternion=DOWN))
        assert inside.status is PlanStatus.GOAL_INVALID, (planner, inside.message)
        far = planner.plan(robot=arm, start=start, goal=Pose(position=np.array([1.6, 0.0, 0.3]), quaternion=DOWN))
        assert far.status is PlanStatus.NO_IK_SOLUTION, (planner, far.message)
        below = arm.inverse_kinematics(Pose(position=np.array([0.7, -0.2, -0.05]), quaternion=DOWN))
        assert below is not None and not arm.is_state_valid(below)  # the hand is in the table
        sunk = planner.plan(robot=arm, start=below, goal=Pose(position=RIGHT, quaternion=DOWN))
        assert sunk.status is PlanStatus.START_INVALID, (planner, sunk.message)
        assert inside.path is None and far.path is None and sunk.path is None


def test_ik_descends_on_a_straight_line_within_a_millimetre_and_refuses_the_blocked_one(cell):
    arm = cell.arm
    start = _start(cell)
    planner = IKPlanner()
    blocked = planner.plan(robot=arm, start=start, goal=Pose(position=RIGHT, quaternion=DOWN))
    assert blocked.status is PlanStatus.FAILED and "blocked" in blocked.message
    arm.execute_path(np.stack([start]))
    goal = Pose(position=LEFT - [0.0, 0.0, 0.18], quaternion=DOWN)
    result = planner.plan(robot=arm, start=start, goal=goal)
    assert result.status is PlanStatus.SOLVED, result.message
    assert result.path is not None
    for q in result.path:
        position = arm.forward_kinematics(q).position
        assert np.linalg.norm(position[:2] - LEFT[:2]) < 1e-3  # on the vertical line
    assert np.max(np.abs(np.diff(result.path, axis=0))) <= 0.25
    assert arm.execute_path(result.path).success
    assert np.linalg.norm(arm.end_effector_pose().position - goal.position) < 1e-3


def test_the_fingers_catch_only_what_lies_between_them(cell):
    arm = cell.arm
    ompl = OMPLPlanner({"time_limit": 10.0})
    start = _start(cell)
    beside = Pose(position=np.array([0.65, 0.2, 0.2]), quaternion=DOWN)  # 5 cm along the fingers' width: not between
    route = ompl.plan(robot=arm, start=start, goal=beside)
    assert route.solved and route.path is not None and arm.execute_path(route.path).success
    assert arm.move_to(Pose(position=np.array([0.65, 0.2, 0.012]), quaternion=DOWN), linear=True).success
    assert arm.close_gripper().attached is None
    arm.open_gripper()
    assert arm.move_to(beside, linear=True).success
    assert arm.move_to(Pose(position=RIGHT, quaternion=DOWN), linear=True).success
    assert arm.move_to(Pose(position=np.array([0.6, 0.2, 0.012]), quaternion=DOWN), linear=True).success
    assert arm.close_gripper().attached == "cube"
    assert arm.move_to(Pose(position=RIGHT, quaternion=DOWN), linear=True).success
    cube = cell.data.xpos[cell.graspable()[1][0]]
    assert cube[2] > 0.15  # lifted with the hand


def test_place_and_move_primitives_through_the_planner():
    from manipipe.registry import get_registry

    cell = MujocoWorkcell(objects=[("cube", (0.6, 0.2, 0.01))])  # no wall: the arm cannot reach down behind it
    registry = get_registry()
    pick, place, move = (registry.build("primitive", name, {}) for name in ("pick", "place", "move"))
    arm, ompl = cell.arm, OMPLPlanner({"time_limit": 10.0, "simplify": True})
    assert arm.execute_path(_start(cell)[None]).success
    nothing = place.execute(robot=arm, target=Pose(position=np.array([0.6, -0.2, 0.0])), planner=ompl)
    assert not nothing.success and nothing.failure == "nothing_held"
    moved = move.execute(robot=arm, target=Pose(position=RIGHT), planner=ompl)
    assert moved.success and np.linalg.norm(arm.end_effector_pose().position - RIGHT) < 1e-3
    picked = pick.execute(robot=arm, target=Pose(position=np.array([0.6, 0.2, 0.01])), planner=ompl)
    assert picked.success and arm.holding == "cube"
    spot = np.array([0.45, -0.2, 0.01])
    placed = place.execute(robot=arm, target=Pose(position=spot), planner=ompl)
    assert placed.success and placed.info["placed"] == "cube" and arm.holding is None
    cell.step(250)  # let it settle
    cube = cell.data.xpos[cell.graspable()[1][0]]
    assert np.linalg.norm(cube[:2] - spot[:2]) < 2e-3  # put down where it was to go
    assert abs(cube[2] - 0.01) < 2e-3
