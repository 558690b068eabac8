"""Contract checks for planners, on the three-link :class:`~.planar_arm.PlanarArm` whose answers are known.

A planner must: join start and goal with a path whose every state, and every point between, is
collision-free; reach a goal pose within 1 mm; and say why when it cannot, with the right
status: ``start_invalid``, ``goal_invalid``, ``no_ik_solution``, and for a goal in a free region
the start cannot reach, a failure (``timeout`` for a sampling planner) within its time limit.
"""

from __future__ import annotations

import numpy as np

from ..interfaces import Component, Planner
from ..types import PlanResult, PlanStatus, Pose
from .base import Check, _expect_input_error, _fail, as_role
from .planar_arm import PlanarArm

__all__ = [
    "PLANNER_CHECKS",
    "check_planner_goes_round_an_obstacle_or_says_blocked",
    "check_planner_joins_start_and_goal",
    "check_planner_reaches_a_goal_pose",
    "check_planner_rejects_bad_input",
    "check_planner_reports_an_invalid_goal",
    "check_planner_reports_an_invalid_start",
    "check_planner_reports_an_unreachable_pose",
    "check_planner_stops_at_its_time_limit",
]

DENSE = 0.002
"""Joint-space spacing (rad) at which a returned path is re-checked."""

WALL = (0.25, 0.0, 0.05)
"""An obstacle the first link sweeps for |q1| < 0.2: with q1 limited to +-1.5 it splits the free space."""




def _check_path(component: Component, arm: PlanarArm, result: PlanResult, start: np.ndarray,
                goal: np.ndarray | None) -> None:
    if not result.solved or result.path is None:
        _fail(component, f"no path in free space: {result.status.value} ({result.message})")
    path = np.asarray(result.path)
    if path.ndim != 2 or path.shape[1] != arm.dof:
        _fail(component, f"the path must be (K, {arm.dof}), got {path.shape}")
    if not np.allclose(path[0], start, atol=1e-9):
        _fail(component, f"the path starts at {path[0]}, not at the start {start}")
    if goal is not None and not np.allclose(path[-1], goal, atol=1e-6):
        _fail(component, f"the path ends at {path[-1]}, not at the goal {goal}")
    if not arm.is_path_valid(path, resolution=DENSE):
        _fail(component, f"the path collides when re-checked every {DENSE} rad")
    if result.planning_time < 0.0:
        _fail(component, f"planning_time is negative ({result.planning_time})")


def check_planner_joins_start_and_goal(component: Component) -> None:
    """A joint goal in free space: solved, from the start to the goal, collision-free everywhere."""
    planner = as_role(component, Planner, copy=True)
    arm = PlanarArm([(-0.6, -0.6, 0.1)])
    start, goal = np.array([0.3, 0.5, -0.5]), np.array([1.0, -0.4, 0.6])
    _check_path(component, arm, planner.plan(robot=arm, start=start, goal=goal), start, goal)


def check_planner_goes_round_an_obstacle_or_says_blocked(component: Component) -> None:
    """An obstacle on the straight joint-space line: a path that avoids it, or a failure, never a collision."""
    planner = as_role(component, Planner, copy=True)
    start, goal = np.array([-0.8, 0.6, 0.6]), np.array([0.8, 0.6, 0.6])
    tip, _ = PlanarArm().forward((start + goal) / 2)
    arm = PlanarArm([(float(tip[0]), float(tip[1]), 0.06)])
    if arm.is_path_valid(np.stack([start, goal]), resolution=DENSE):
        _fail(component, "kit error: the straight line should be blocked")
    result = planner.plan(robot=arm, start=start, goal=goal)
    if result.solved:
        _check_path(component, arm, result, start, goal)
    elif result.path is not None:
        _fail(component, f"a {result.status.value} result carries a path")


def check_planner_reaches_a_goal_pose(component: Component) -> None:
    """A reachable goal pose: a path whose last configuration puts the grasp frame within 1 mm of it."""
    planner = as_role(component, Planner, copy=True)
    arm = PlanarArm()
    start = np.array([0.3, 0.5, -0.5])
    target = arm.forward_kinematics(np.array([0.9, -0.3, 0.4]))
    result = planner.plan(robot=arm, start=start, goal=target)
    _check_path(component, arm, result, start, None)
    assert result.path is not None
    reached = arm.forward_kinematics(result.path[-1])
    error = float(np.linalg.norm(reached.position - target.position))
    if error > 1e-3:
        _fail(component, f"the path ends {error * 1000:.2f} mm from the goal pose (at most 1 mm)")


def _expect(component: Component, result: PlanResult, status: PlanStatus, what: str) -> None:
    if result.status is not status:
        _fail(component, f"{what}: expected status {status.value}, got {result.status.value} ({result.message})")
    if result.path is not None:
        _fail(component, f"{what}: a {result.status.value} result carries a path")


def check_planner_reports_an_invalid_start(component: Component) -> None:
    """A start in collision is ``start_invalid``, with no path."""
    planner = as_role(component, Planner, copy=True)
    arm = PlanarArm([WALL])
    result = planner.plan(robot=arm, start=np.array([0.0, 0.5, 0.5]), goal=np.array([1.0, 0.5, 0.5]))
    _expect(component, result, PlanStatus.START_INVALID, "a start whose first link crosses an obstacle")


def check_planner_reports_an_invalid_goal(component: Component) -> None:
    """A goal configuration in collision is ``goal_invalid``, with no path."""
    planner = as_role(component, Planner, copy=True)
    arm = PlanarArm([WALL])
    result = planner.plan(robot=arm, start=np.array([1.0, 0.5, 0.5]), goal=np.array([0.0, 0.5, 0.5]))
    _expect(component, result, PlanStatus.GOAL_INVALID, "a goal whose first link crosses an obstacle")


def check_planner_reports_an_unreachable_pose(component: Component) -> None:
    """A goal pose beyond the arm's reach is ``no_ik_solution``, with no path."""
    planner = as_role(component, Planner, copy=True)
    arm = PlanarArm()
    result = planner.plan(robot=arm, start=np.array([0.3, 0.5, -0.5]), goal=Pose.from_xyz_yaw(3.0, 0.0, 0.0))
    _expect(component, result, PlanStatus.NO_IK_SOLUTION, "a pose 3 m away (the arm reaches 1.2 m)")


def check_planner_stops_at_its_time_limit(component: Component) -> None:
    """A valid goal in a free region the start cannot reach: not solved, no path, back within the limit."""
    planner = as_role(component, Planner, copy=True)
    arm = PlanarArm([WALL])
    limit = 0.3
    result = planner.plan(robot=arm, start=np.array([-1.0, 0.5, 0.5]), goal=np.array([1.0, 0.5, 0.5]),
                          time_limit=limit)
    if result.solved or result.path is not None:
        _fail(component, "solved a problem whose start and goal lie in separate free regions")
    if result.status not in (PlanStatus.TIMEOUT, PlanStatus.FAILED):
        _fail(component, f"expected timeout (or failed, for a planner that does not search), got "
                         f"{result.status.value}")
    if result.planning_time > limit + 2.0:
        _fail(component, f"took {result.planning_time:.2f} s with a {limit} s time limit")


def check_planner_rejects_bad_input(component: Component) -> None:
    """A start of the wrong size or a negative time limit is an InputError, not a crash or a plan."""
    planner = as_role(component, Planner, copy=True)
    arm = PlanarArm()
    _expect_input_error(component, "a start of 5 values for a 3-joint arm",
                        lambda: planner.plan(robot=arm, start=np.zeros(5), goal=np.zeros(3)))
    _expect_input_error(component, "time_limit=-1",
                        lambda: planner.plan(robot=arm, start=np.zeros(3), goal=np.zeros(3), time_limit=-1.0))


PLANNER_CHECKS: tuple[Check, ...] = (
    check_planner_joins_start_and_goal,
    check_planner_goes_round_an_obstacle_or_says_blocked,
    check_planner_reaches_a_goal_pose,
    check_planner_reports_an_invalid_start,
    check_planner_reports_an_invalid_goal,
    check_planner_reports_an_unreachable_pose,
    check_planner_stops_at_its_time_limit,
    check_planner_rejects_bad_input,
)
"""Every planner check, in order."""
