"""Planners: a start configuration and a goal in, a joint-space path (or a structured failure) out."""

from __future__ import annotations

import abc
import dataclasses
import time
from typing import ClassVar

import numpy as np

from ..errors import InvalidInputError
from ..types import FloatArray, PlanResult, PlanStatus, Pose
from .component import Component
from .robot import Robot


class Planner(Component):
    """Plans joint-space motion for a scene's :class:`Robot`.

    The goal is a grasp-frame :class:`Pose` (the planner solves IK) or a goal configuration. A plan
    that cannot be made is a :class:`PlanResult` with a status (no IK solution, start or goal
    invalid, timeout), never an exception.
    """

    role: ClassVar[str] = "planner"

    def plan(
        self, *, robot: Robot, start: FloatArray, goal: Pose | FloatArray, time_limit: float | None = None
    ) -> PlanResult:
        """Plan from ``start`` to ``goal`` within ``time_limit`` seconds (the config's default when None).

        A start the robot's checker refuses is ``start_invalid`` without asking the planner; the
        result's ``planning_time`` is the whole call's.
        """
        start = np.asarray(start, dtype=float)
        if start.shape != (robot.dof,) or not np.all(np.isfinite(start)):
            raise InvalidInputError(
                f"{self.registry_name}: start must be {robot.dof} finite joint values, got shape {start.shape}"
            )
        if not isinstance(goal, Pose):
            goal = np.asarray(goal, dtype=float)
            if goal.shape != (robot.dof,) or not np.all(np.isfinite(goal)):
                raise InvalidInputError(
                    f"{self.registry_name}: goal must be a Pose or {robot.dof} finite joint values, "
                    f"got shape {goal.shape}"
                )
        if time_limit is not None and not (np.isfinite(time_limit) and time_limit > 0):
            raise InvalidInputError(f"{self.registry_name}: time_limit must be a positive number, got {time_limit}")
        began = time.perf_counter()
        if not robot.is_state_valid(start):
            result = PlanResult(status=PlanStatus.START_INVALID,
                                message="the start configuration is in collision or outside the joint limits")
        else:
            result = self._plan(robot=robot, start=start, goal=goal, time_limit=time_limit)
        return dataclasses.replace(result, planning_time=time.perf_counter() - began)

    def reseed(self, seed: int) -> None:
        """Restart whatever the planner samples from ``seed`` (each episode does, so a resumed run plans alike)."""
        del seed

    @abc.abstractmethod
    def _plan(
        self, *, robot: Robot, start: FloatArray, goal: Pose | FloatArray, time_limit: float | None
    ) -> PlanResult:
        """Plan on validated inputs from a valid start (the caller sets ``planning_time``)."""
