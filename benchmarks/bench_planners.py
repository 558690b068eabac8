"""Planning: the ``ompl`` planner next to a plain OMPL script on the same problem, and IK per target.

Groups (one report table each):

* ``ompl_solve``: one joint-space solve of the Panda in the MuJoCo workcell (a wall between start
  and goal, the arm's collision checker with its 1 cm clearance as validity, resolution 0.001,
  stop at the first exact solution) by ``OMPLPlanner.plan`` for RRTConnect, PRM and KPIECE1,
  each next to a plain script with the ``ompl`` API (its space, space information and validity
  checker built once, a fresh problem definition and planner per solve, as a script would).
  Every call is one solve with OMPL's sampling going on, so the statistics are over solves.
* ``ik``: one top-down target (cycling through 50 in the reachable table area) solved by
  :func:`manipipe.core.kinematics.solve_ik` on the MuJoCo Panda and on the PyBullet twin, next to
  pybullet's ``calculateInverseKinematics`` with the accurate recipe of FACTS.md (200 iterations,
  residual 1e-5, re-solved from its last answer up to 10 times); each setup records the median
  and worst position error over the 50 targets.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import Any

import numpy as np

from benchmarks.common import Benchmark, Prepared
from manipipe.core.kinematics import solve_ik
from manipipe.core.scenes.robot_descriptions import arm_description
from manipipe.core.types import Pose
from manipipe.plugins.planners.ompl.planner import OMPLPlanner, import_ompl
from manipipe.plugins.simulators.mujoco.workcell import Box, MujocoWorkcell

PACKAGES = ("ompl", "mujoco", "pybullet")
"""Distributions whose versions the runner records for this module."""

PLANNERS = ("RRTConnect", "PRM", "KPIECE1")
WALL = Box(name="wall", centre=(0.5, 0.0, 0.15), half=(0.02, 0.25, 0.15))
LEFT = np.array([0.4, -0.2, 0.2])
RIGHT = np.array([0.6, 0.2, 0.2])
TARGETS = 50


def _problem() -> tuple[MujocoWorkcell, np.ndarray, np.ndarray]:
    cell = MujocoWorkcell(obstacles=[WALL])
    arm = cell.arm
    start = arm.inverse_kinematics(Pose(position=LEFT))
    assert start is not None
    goal = arm.inverse_kinematics(Pose(position=RIGHT), seed=start)
    assert goal is not None and arm.is_state_valid(start) and arm.is_state_valid(goal)
    return cell, start, goal


def _framework(name: str) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        cell, start, goal = _problem()
        planner = OMPLPlanner({"planner": name, "time_limit": 30.0, "seed": int(rng.integers(1 << 30))})

        def solve() -> object:
            result = planner.plan(robot=cell.arm, start=start, goal=goal)
            if not result.solved:
                raise RuntimeError(f"{name}: {result.status.value} ({result.message})")
            return result

        return Prepared(func=solve, info={"dof": 7, "checker": "MujocoArm.is_state_valid (1 cm clearance)"})

    return setup


def _plain(name: str) -> Callable[[np.random.Generator], Prepared]:
    def setup(rng: np.random.Generator) -> Prepared:
        base, geometric, util = import_ompl()
        cell, start, goal = _problem()
        arm = cell.arm
        util.setLogLevel(util.LogLevel.LOG_NONE)
        util.RNG.setSeed(int(rng.integers(1, 1 << 30)))
        util.setLogLevel(util.LogLevel.LOG_WARN)
        space = base.RealVectorStateSpace(7)
        bounds = base.RealVectorBounds(7)
        for i, (low, high) in enumerate(arm.joint_limits):
            bounds.setLow(i, float(low))
            bounds.setHigh(i, float(high))
        space.setBounds(bounds)
        info = base.SpaceInformation(space)
        info.setStateValidityChecker(lambda state: arm.is_state_valid(np.array([state[i] for i in range(7)])))
        info.setStateValidityCheckingResolution(0.001)
        info.setup()
        start_state, goal_state = info.allocState(), info.allocState()
        for i in range(7):
            start_state[i] = float(start[i])
            goal_state[i] = float(goal[i])

        def solve() -> object:
            problem = base.ProblemDefinition(info)
            problem.setStartAndGoalStates(start_state, goal_state)
            planner = getattr(geometric, name)(info)
            planner.setProblemDefinition(problem)
            planner.setup()
            planner.solve(base.plannerOrTerminationCondition(
                base.timedPlannerTerminationCondition(30.0), base.exactSolnPlannerTerminationCondition(problem)))
            if not problem.hasExactSolution():
                raise RuntimeError(f"plain {name}: no exact solution")
            path = problem.getSolutionPath()
            return [[path.getState(k)[i] for i in range(7)] for k in range(path.getStateCount())]

        return Prepared(func=solve, info={"dof": 7, "checker": "the same is_state_valid"})

    return setup


def _targets(rng: np.random.Generator) -> list[Pose]:
    return [Pose.from_xyz_yaw(float(rng.uniform(0.35, 0.65)), float(rng.uniform(-0.25, 0.25)),
                              float(rng.uniform(0.02, 0.25)), yaw=float(rng.uniform(-1.5, 1.5)))
            for _ in range(TARGETS)]


def _errors_info(errors: list[float]) -> dict[str, Any]:
    return {"targets": len(errors), "median_error_mm": round(float(np.median(errors)) * 1000, 5),
            "max_error_mm": round(float(np.max(errors)) * 1000, 5)}


def _ik_mujoco(rng: np.random.Generator) -> Prepared:
    cell = MujocoWorkcell()
    arm = cell.arm
    targets = _targets(rng)
    errors = []
    for target in targets:
        q = arm.inverse_kinematics(target, seed=arm.home)
        errors.append(np.inf if q is None else float(np.linalg.norm(arm.forward_kinematics(q).position
                                                                   - target.position)))
    cycle = itertools.cycle(targets)
    ik_rng = np.random.default_rng(0)

    def solve() -> object:
        return solve_ik(arm.kinematics, next(cycle), seed=arm.home, rng=ik_rng)

    return Prepared(func=solve, info=_errors_info(errors))


def _pybullet_twin() -> tuple[Any, Any]:
    from manipipe.plugins.simulators.pybullet.arm import PybulletArmTwin

    description = arm_description("panda")
    twin = PybulletArmTwin(description, base=(0.0, 0.0, 0.0), yaw=0.0, boxes=[])
    twin.set_fingers(description.finger_open)
    return twin, description


def _ik_pybullet_twin(rng: np.random.Generator) -> Prepared:
    twin, description = _pybullet_twin()
    home = np.array(description.home)
    targets = _targets(rng)
    ik_rng = np.random.default_rng(0)
    errors = []
    for target in targets:
        solution = solve_ik(twin, target, seed=home, rng=ik_rng)
        errors.append(float(np.linalg.norm(twin.forward(solution.q)[0] - target.position)))
    cycle = itertools.cycle(targets)

    def solve() -> object:
        return solve_ik(twin, next(cycle), seed=home, rng=ik_rng)

    return Prepared(func=solve, info=_errors_info(errors))


def _ik_pybullet_plain(rng: np.random.Generator) -> Prepared:
    from manipipe.plugins.simulators.pybullet.model import import_pybullet

    p = import_pybullet()
    twin, description = _pybullet_twin()
    home = list(description.home)
    targets = _targets(rng)
    client, body, link = twin.client, twin.body, twin.joints.grasp_link
    tool = np.asarray(description.tool_quaternion)

    def hand_orientation(pose: Pose) -> list[float]:  # the tool frame turned back to the URDF link's, xyzw
        w1, x1, y1, z1 = pose.quaternion
        w2, x2, y2, z2 = (tool[0], -tool[1], -tool[2], -tool[3])
        w, x, y, z = (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                      w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)
        return [float(x), float(y), float(z), float(w)]

    def solve_one(pose: Pose) -> float:
        for joint, value in zip(twin.joints.arm, home, strict=True):
            p.resetJointState(body, joint, value, physicsClientId=client)
        orientation = hand_orientation(pose)
        error = np.inf
        for _ in range(10):
            q = p.calculateInverseKinematics(body, link, pose.position.tolist(), orientation, maxNumIterations=200,
                                             residualThreshold=1e-5, physicsClientId=client)
            for joint, value in zip(twin.joints.arm, q[:7], strict=True):
                p.resetJointState(body, joint, value, physicsClientId=client)
            reached = p.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=client)[4]
            error = float(np.linalg.norm(np.asarray(reached) - pose.position))
            if error < 1e-4:
                break
        return error

    errors = [solve_one(target) for target in targets]
    cycle = itertools.cycle(targets)
    return Prepared(func=lambda: solve_one(next(cycle)), info=_errors_info(errors))


def benchmarks() -> list[Benchmark]:
    """The OMPL solves (framework next to plain), then IK per target."""
    out: list[Benchmark] = []
    for name in PLANNERS:
        key = name.lower()
        params = {"planner": name, "arm": "panda (MuJoCo)", "obstacle": "a wall between start and goal",
                  "resolution": 0.001, "clearance_m": 0.01}
        out.append(Benchmark(name=f"ompl_{key}_plain", group="ompl_solve", setup=_plain(name), params=params,
                             description=f"plain ompl script: {name} solve, first exact solution"))
        out.append(Benchmark(name=f"ompl_{key}", group="ompl_solve", setup=_framework(name), params=params,
                             baseline=f"ompl_{key}_plain",
                             description=f"OMPLPlanner({name}).plan(robot, start, goal): space, problem, solve, path"))
    ik_params = {"arm": "panda", "targets": TARGETS, "tolerance_m": 1e-4}
    out += [
        Benchmark(name="ik_pybullet_calculate", group="ik", setup=_ik_pybullet_plain, params=ik_params,
                  description="pybullet calculateInverseKinematics, 200 iterations, residual 1e-5, up to 10 "
                              "re-solves (FACTS.md); per target"),
        Benchmark(name="ik_pybullet_twin", group="ik", setup=_ik_pybullet_twin, params=ik_params,
                  baseline="ik_pybullet_calculate",
                  description="solve_ik (damped least squares, tolerance-driven) on the PyBullet twin; per target"),
        Benchmark(name="ik_mujoco", group="ik", setup=_ik_mujoco, params=ik_params,
                  description="solve_ik on the MuJoCo Panda (mj_jacBody); per target"),
    ]
    return out
