"""The ``pick``, ``drop``, ``place`` and ``move`` motion primitives (paper Sec. III).

For a floating gripper or an arm. ``pick``, ``drop`` and ``place`` approach from above at
``z* + approach_height``, move along a vertical straight line to the table, act, and rise back;
``move`` takes the tool frame to a pose.
With an arm, moves between approach points go through the planner and the vertical segments are
Cartesian straight lines; the floating gripper moves directly. ``drop`` lets go of whatever is held
(or nothing); ``place`` puts down what is held and fails when nothing is.
"""

from __future__ import annotations

import numpy as np

from ..interfaces.planner import Planner
from ..interfaces.primitive import MotionPrimitive
from ..interfaces.robot import Robot
from ..types import Pose, PrimitiveResult
from .config import PrimitiveConfig


def _above(target: Pose, height: float) -> Pose:
    position = np.array(target.position, dtype=float)
    position[2] += height
    return Pose(position=position, quaternion=np.array(target.quaternion, dtype=float))


def _combine(results: list[PrimitiveResult], *, success: bool, failure: str | None = None, message: str = "",
             info: dict[str, object] | None = None) -> PrimitiveResult:
    trajectories = [r.trajectory for r in results if r.trajectory is not None and len(r.trajectory)]
    return PrimitiveResult(
        success=success, failure=failure, message=message,
        trajectory=np.concatenate(trajectories) if trajectories else None,
        sim_time=float(sum(r.sim_time for r in results)), info=info or {},
    )


def move(robot: Robot, pose: Pose, *, planner: Planner | None, linear: bool) -> PrimitiveResult:
    """Move the grasp frame to ``pose``: a planned joint path for an arm (Cartesian line when ``linear``)."""
    if planner is None or linear or robot.kind == "floating_gripper":
        return robot.move_to(pose, linear=linear)
    plan = planner.plan(robot=robot, start=robot.joint_positions(), goal=pose)
    if not plan.solved or plan.path is None:
        return PrimitiveResult(success=False, failure=f"plan_{plan.status.value}", message=plan.message)
    return robot.execute_path(plan.path)


class PickPrimitive(MotionPrimitive):
    """Approach above the target, descend, close the gripper, lift; nothing caught is a void grasp."""

    Config = PrimitiveConfig
    config: PrimitiveConfig
    action = "pick"

    def _execute(self, *, robot: Robot, target: Pose, planner: Planner | None) -> PrimitiveResult:
        cfg = self.config
        robot.open_gripper()
        done: list[PrimitiveResult] = []
        for pose, linear in ((_above(target, cfg.approach_height), False), (_above(target, cfg.clearance), True)):
            result = move(robot, pose, planner=planner, linear=linear)
            done.append(result)
            if not result.success:
                return _combine(done, success=False, failure=result.failure, message=result.message)
        grip = robot.close_gripper()
        lift = move(robot, _above(target, cfg.approach_height), planner=planner, linear=True)
        done.append(lift)
        if not lift.success:
            return _combine(done, success=False, failure=lift.failure, message=lift.message)
        if grip.attached is None:
            return _combine(done, success=False, failure="void_grasp", message=grip.message or "nothing within reach")
        return _combine(done, success=True, info={"attached": grip.attached})


class DropPrimitive(MotionPrimitive):
    """Carry what is held to above the target, lower it, open the gripper and retreat upwards."""

    Config = PrimitiveConfig
    config: PrimitiveConfig
    action = "drop"

    def _execute(self, *, robot: Robot, target: Pose, planner: Planner | None) -> PrimitiveResult:
        cfg = self.config
        done: list[PrimitiveResult] = []
        for pose, linear in ((_above(target, cfg.approach_height), False), (_above(target, cfg.clearance), True)):
            result = move(robot, pose, planner=planner, linear=linear)
            done.append(result)
            if not result.success:
                robot.open_gripper()
                return _combine(done, success=False, failure=result.failure, message=result.message)
        robot.open_gripper()
        retreat = move(robot, _above(target, cfg.approach_height), planner=planner, linear=True)
        done.append(retreat)
        if not retreat.success:
            return _combine(done, success=False, failure=retreat.failure, message=retreat.message)
        return _combine(done, success=True)


class PlacePrimitive(DropPrimitive):
    """Put down what is held at the target (carry above it, lower, open, retreat); nothing held fails."""

    action = "place"

    def _execute(self, *, robot: Robot, target: Pose, planner: Planner | None) -> PrimitiveResult:
        held = robot.holding
        if held is None:
            return PrimitiveResult(success=False, failure="nothing_held", message="place: the gripper holds nothing")
        result = super()._execute(robot=robot, target=target, planner=planner)
        if result.success:
            info = dict(result.info)
            info["placed"] = held
            return PrimitiveResult(success=True, trajectory=result.trajectory, sim_time=result.sim_time, info=info)
        return result


class MovePrimitive(MotionPrimitive):
    """Take the tool frame to the target pose: planned for an arm, straight for the floating gripper."""

    Config = PrimitiveConfig
    config: PrimitiveConfig
    action = "move"

    def _execute(self, *, robot: Robot, target: Pose, planner: Planner | None) -> PrimitiveResult:
        return move(robot, target, planner=planner, linear=False)
