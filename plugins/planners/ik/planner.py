"""The ``ik`` planner: Cartesian straight lines solved by IK at waypoints, or a straight joint-space line.

A goal pose is reached along a straight Cartesian line from the current grasp-frame pose (position
linear, orientation slerped; :func:`manipipe.core.kinematics.cartesian_path`), each waypoint solved
from the previous solution so the joints move continuously; the primitives' approach, descend
and lift segments are such lines. Where that line breaks (a joint limit or a singularity on the
way) the planner goes along a straight joint-space line to the goal's IK solution instead
(``joint_fallback``). A goal configuration is reached along a straight joint-space
line. Every path is re-checked for collisions every ``resolution`` radians.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from manipipe.core.config import ComponentConfig
from manipipe.core.interfaces.planner import Planner
from manipipe.core.interfaces.robot import Robot
from manipipe.core.kinematics import cartesian_path, solve_ik
from manipipe.core.types import FloatArray, PlanResult, PlanStatus, Pose

from .config import IKPlannerConfig

__all__ = ["IKPlanner"]


class IKPlanner(Planner):
    """Straight-line motion with accurate IK, joint limits and collision checks."""

    Config: ClassVar[type[ComponentConfig]] = IKPlannerConfig
    config: IKPlannerConfig

    def __init__(self, config: ComponentConfig | Mapping[str, Any] | None = None) -> None:
        super().__init__(config)
        self.rng = np.random.default_rng(self.config.seed)

    def reseed(self, seed: int) -> None:
        """Restart the IK restarts' generator from ``seed``."""
        self.rng = np.random.default_rng(seed)

    def _plan(self, *, robot: Robot, start: FloatArray, goal: Pose | FloatArray, time_limit: float | None,
              ) -> PlanResult:
        cfg = self.config
        began = time.perf_counter()

        if isinstance(goal, Pose):
            kinematics = robot.kinematics
            if kinematics is None:
                target = robot.inverse_kinematics(goal, seed=start)
                if target is None:
                    return PlanResult(status=PlanStatus.NO_IK_SOLUTION, message="the goal pose is out of reach")
                path = np.stack([start, target])
            else:
                end = solve_ik(kinematics, goal, seed=start, rng=self.rng, restarts=cfg.restarts,
                               position_tolerance=cfg.position_tolerance,
                               orientation_tolerance=cfg.orientation_tolerance, max_iterations=cfg.max_iterations)
                if not end.success:
                    return PlanResult(
                        status=PlanStatus.NO_IK_SOLUTION,
                        message=f"no IK solution within tolerance (best {end.position_error * 1000:.2f} mm, "
                                f"{np.degrees(end.orientation_error):.2f} deg)")
                if not robot.is_state_valid(end.q):
                    return PlanResult(status=PlanStatus.GOAL_INVALID,
                                      message="the goal pose's IK solution is in collision")
                line = cartesian_path(kinematics, start, goal, rng=self.rng, step=cfg.cartesian_step,
                                      max_joint_step=cfg.max_joint_step, position_tolerance=cfg.position_tolerance,
                                      orientation_tolerance=cfg.orientation_tolerance)
                if line.path is None:
                    broken = (f"the straight line breaks at waypoint {line.failed_at} of {len(line.waypoints)} "
                              f"({line.failure})")
                    if not cfg.joint_fallback:
                        return PlanResult(status=PlanStatus.FAILED, message=broken)
                    path = np.stack([start, end.q])
                    if not robot.is_path_valid(path, resolution=cfg.resolution):
                        return PlanResult(status=PlanStatus.FAILED,
                                          message=f"{broken}, and the joint-space line is blocked")
                else:
                    path = line.path
        else:
            if not robot.is_state_valid(goal):
                return PlanResult(status=PlanStatus.GOAL_INVALID,
                                  message="the goal configuration is in collision or outside the joint limits")
            path = np.stack([start, goal])
        limit = time_limit if time_limit is not None else cfg.time_limit
        if time.perf_counter() - began > limit:
            return PlanResult(status=PlanStatus.TIMEOUT, message=f"over the {limit} s time limit")
        if not robot.is_path_valid(path, resolution=cfg.resolution):
            return PlanResult(status=PlanStatus.FAILED, message="the straight path is blocked (a collision along it)")
        return PlanResult(status=PlanStatus.SOLVED, path=path)
