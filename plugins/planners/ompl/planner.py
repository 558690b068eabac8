"""The ``ompl`` planner: OMPL 2 geometric planning in joint space, the scene's collision checker as validity.

The robot's joint limits bound a ``RealVectorStateSpace``; ``Robot.is_state_valid`` (the scene's
collision checker) is the state validity checker, checked along motions every ``resolution`` of the
space's extent; the planner is any geometric planner OMPL offers, by name. A goal pose is turned
into a goal configuration by IK first (up to ``goal_attempts`` solutions, until one is
collision-free). Every outcome is a :class:`~manipipe.core.types.PlanResult`: solved, no IK
solution, start invalid, goal invalid, or timeout (including an approximate solution only), with
the planning time.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator, Mapping
from typing import Any, ClassVar

import numpy as np

from manipipe.core.config import ComponentConfig
from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces.planner import Planner
from manipipe.core.interfaces.robot import Robot
from manipipe.core.kinematics import solve_ik
from manipipe.core.types import FloatArray, PlanResult, PlanStatus, Pose

from .config import OMPLPlannerConfig

__all__ = ["OMPLPlanner", "import_ompl"]


def import_ompl() -> tuple[Any, Any, Any]:
    """``(ompl.base, ompl.geometric, ompl.util)`` with OMPL's console output limited to warnings.

    Raises:
        InvalidInputError: the OMPL bindings are not installed.
    """
    try:
        from ompl import base, geometric, util
    except ImportError as error:
        raise InvalidInputError(f"planner 'ompl' needs the OMPL 2 Python bindings ({error}); "
                                "pip install 'manipipe[ompl]'") from None
    util.setLogLevel(util.LogLevel.LOG_WARN)
    return base, geometric, util


@contextlib.contextmanager
def _quiet(util: Any) -> Iterator[None]:
    """OMPL's log off for the block (re-seeding logs an error once sampling has started)."""
    util.setLogLevel(util.LogLevel.LOG_NONE)
    try:
        yield
    finally:
        util.setLogLevel(util.LogLevel.LOG_WARN)


class OMPLPlanner(Planner):
    """Joint-space planning with an OMPL geometric planner chosen by name."""

    Config: ClassVar[type[ComponentConfig]] = OMPLPlannerConfig
    config: OMPLPlannerConfig

    def __init__(self, config: ComponentConfig | Mapping[str, Any] | None = None) -> None:
        super().__init__(config)
        self._base, self._geometric, self._util = import_ompl()
        if not hasattr(self._geometric, self.config.planner):
            available = sorted(n for n in dir(self._geometric) if n[:1].isupper())
            raise InvalidInputError(f"ompl: this OMPL has no geometric planner {self.config.planner!r} "
                                    f"(valid choices: {', '.join(available)})")
        self.reseed(self.config.seed)

    def reseed(self, seed: int) -> None:
        """Restart OMPL's sampling and the goal IK's restarts from ``seed``."""
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self._plans = 0

    def _goal_configuration(self, robot: Robot, start: FloatArray, goal: Pose) -> tuple[FloatArray | None, PlanStatus,
                                                                                        str]:
        """A collision-free configuration reaching ``goal``, or why there is none."""
        cfg = self.config
        kinematics = robot.kinematics
        reached = False
        for attempt in range(cfg.goal_attempts):
            seed = start if attempt == 0 else self.rng.uniform(robot.joint_limits[:, 0], robot.joint_limits[:, 1])
            if kinematics is None:
                q = robot.inverse_kinematics(goal, seed=seed)
            else:
                solution = solve_ik(kinematics, goal, seed=seed, rng=self.rng, restarts=0,
                                    position_tolerance=cfg.position_tolerance,
                                    orientation_tolerance=cfg.orientation_tolerance)
                q = solution.q if solution.success else None
            if q is None:
                continue
            reached = True
            if robot.is_state_valid(q):
                return q, PlanStatus.SOLVED, ""
        if reached:
            return None, PlanStatus.GOAL_INVALID, (f"every IK solution of the goal pose found in {cfg.goal_attempts} "
                                                   "attempts is in collision")
        return None, PlanStatus.NO_IK_SOLUTION, f"no IK solution of the goal pose in {cfg.goal_attempts} attempts"

    def _plan(self, *, robot: Robot, start: FloatArray, goal: Pose | FloatArray, time_limit: float | None,
              ) -> PlanResult:
        cfg = self.config
        began = time.perf_counter()

        if isinstance(goal, Pose):
            target, status, message = self._goal_configuration(robot, start, goal)
            if target is None:
                return PlanResult(status=status, message=message)
        else:
            target = goal
            if not robot.is_state_valid(target):
                return PlanResult(status=PlanStatus.GOAL_INVALID,
                                  message="the goal configuration is in collision or outside the joint limits")
        limit = time_limit if time_limit is not None else cfg.time_limit
        remaining = limit - (time.perf_counter() - began)
        if remaining <= 0.0:
            return PlanResult(status=PlanStatus.TIMEOUT, message=f"the goal IK used the whole {limit} s")
        path, message = self._search(robot, start, target, remaining)
        if path is None:
            return PlanResult(status=PlanStatus.TIMEOUT, message=message)
        return PlanResult(status=PlanStatus.SOLVED, path=path)

    def _search(self, robot: Robot, start: FloatArray, goal: FloatArray, seconds: float,
                ) -> tuple[FloatArray | None, str]:
        """Run the OMPL planner; the path ``(K, dof)`` from ``start`` to ``goal``, or None and why."""
        base, geometric, util = self._base, self._geometric, self._util
        cfg = self.config
        dof = robot.dof
        limits = robot.joint_limits
        with _quiet(util):  # one deterministic sampling sequence per (seed, plan number)
            util.RNG.setSeed(1 + self.seed * 100_003 + self._plans)
        self._plans += 1
        space = base.RealVectorStateSpace(dof)
        bounds = base.RealVectorBounds(dof)
        for i in range(dof):
            bounds.setLow(i, float(limits[i, 0]))
            bounds.setHigh(i, float(limits[i, 1]))
        space.setBounds(bounds)
        info = base.SpaceInformation(space)

        def valid(state: Any) -> bool:
            return bool(robot.is_state_valid(np.array([state[i] for i in range(dof)])))

        info.setStateValidityChecker(valid)
        info.setStateValidityCheckingResolution(cfg.resolution)
        info.setup()
        start_state, goal_state = info.allocState(), info.allocState()
        for i in range(dof):
            start_state[i] = float(start[i])
            goal_state[i] = float(goal[i])
        problem = base.ProblemDefinition(info)
        problem.setStartAndGoalStates(start_state, goal_state)
        planner = getattr(geometric, cfg.planner)(info)
        if cfg.range is not None and hasattr(planner, "setRange"):
            planner.setRange(cfg.range)
        planner.setProblemDefinition(problem)
        planner.setup()
        if cfg.stop_at_first_solution:
            status = planner.solve(base.plannerOrTerminationCondition(
                base.timedPlannerTerminationCondition(seconds), base.exactSolnPlannerTerminationCondition(problem)))
        else:
            status = planner.solve(seconds)
        if not problem.hasExactSolution():
            kind = "an approximate solution only" if problem.hasApproximateSolution() else "no solution"
            return None, f"{cfg.planner} found {kind} in {seconds:.2f} s ({status})"
        solution = problem.getSolutionPath()
        if cfg.simplify:
            geometric.PathSimplifier(info).simplifyMax(solution)
        if cfg.interpolate is not None:
            solution.interpolate(cfg.interpolate)
        path = np.array([[solution.getState(k)[i] for i in range(dof)] for k in range(solution.getStateCount())])
        planner.clear()
        problem.clearSolutionPaths()
        return path, ""
