"""Contract checks for motion primitives, on the :class:`~.point_gripper.PointGripper` whose world is known.

By its ``action``: a ``pick`` catches what lies at the target and lifts it, and reports a void
grasp when nothing is there; a ``drop`` or ``place`` puts down what is held at the target (a
``place`` holding nothing fails as ``nothing_held``); a ``move`` ends at the target. Every primitive
returns a physical failure (a blocked move) as a result with ``success=False`` and the reason, never
raises for it, and refuses a target that is not a Pose or an arm without a planner.
"""

from __future__ import annotations

import numpy as np

from ..interfaces import Component, MotionPrimitive
from ..types import Pose
from .base import Check, SkipCheck, _expect_input_error, _fail, as_role
from .point_gripper import PointGripper

__all__ = [
    "PRIMITIVE_CHECKS",
    "check_primitive_does_its_action",
    "check_primitive_rejects_bad_input",
    "check_primitive_reports_a_blocked_move",
]

TARGET = np.array([0.1, -0.05, 0.0])

KNOWN_ACTIONS = ("pick", "drop", "place", "move")
"""The primitive actions whose behaviour :func:`check_primitive_does_its_action` knows."""




def check_primitive_does_its_action(component: Component) -> None:
    """A pick catches and lifts (void when empty), a drop or place puts down what is held, a move arrives."""
    primitive = as_role(component, MotionPrimitive, copy=True)
    action = primitive.action
    if action == "pick":
        robot = PointGripper({"part": TARGET})
        result = primitive.execute(robot=robot, target=Pose(position=TARGET))
        if not result.success or robot.holding != "part":
            _fail(component, f"pick at a part: success={result.success}, holding {robot.holding!r} "
                             f"({result.failure}: {result.message})")
        if float(robot.points["part"][2]) <= TARGET[2] + 0.01:
            _fail(component, "pick left the part on the table (expected it lifted with the fingers)")
        empty = PointGripper({"part": TARGET + np.array([0.3, 0.0, 0.0])})
        void = primitive.execute(robot=empty, target=Pose(position=TARGET))
        if void.success or void.failure != "void_grasp" or empty.holding is not None:
            _fail(component, f"pick where nothing lies: expected failure 'void_grasp', got success={void.success}, "
                             f"failure={void.failure!r}, holding {empty.holding!r}")
    elif action in ("drop", "place"):
        robot = PointGripper({"part": np.array([0.0, 0.0, 0.3])})
        robot.attached = "part"
        result = primitive.execute(robot=robot, target=Pose(position=TARGET))
        part = robot.points["part"]
        if not result.success or robot.holding is not None:
            _fail(component, f"{action} holding a part: success={result.success}, still holding "
                             f"{robot.holding!r} ({result.failure}: {result.message})")
        if float(np.linalg.norm(part[:2] - TARGET[:2])) > 1e-6 or float(part[2]) > TARGET[2] + 0.05:
            _fail(component, f"{action} left the part at {part.round(4).tolist()}, not on the target "
                             f"{TARGET.tolist()}")
        if action == "place":
            idle = PointGripper()
            nothing = primitive.execute(robot=idle, target=Pose(position=TARGET))
            if nothing.success or nothing.failure != "nothing_held":
                _fail(component, f"place holding nothing: expected failure 'nothing_held', got success="
                                 f"{nothing.success}, failure={nothing.failure!r}")
    elif action == "move":
        robot = PointGripper()
        goal = TARGET + np.array([0.0, 0.0, 0.1])
        result = primitive.execute(robot=robot, target=Pose(position=goal))
        if not result.success or float(np.linalg.norm(robot.q - goal)) > 1e-9:
            _fail(component, f"move: success={result.success}, fingers at {robot.q.round(4).tolist()}, target "
                             f"{goal.tolist()}")
    else:
        raise SkipCheck(f"{type(component).__name__}: the kit knows what a {action!r} primitive must do only for "
                        f"the actions {', '.join(KNOWN_ACTIONS)}")


def check_primitive_reports_a_blocked_move(component: Component) -> None:
    """A move the robot refuses (below a forbidden height) is a failed result with its reason, not an error."""
    primitive = as_role(component, MotionPrimitive, copy=True)
    robot = PointGripper({"part": TARGET}, forbidden_z_below=0.02)
    if primitive.action in ("drop", "place"):
        robot.attached = "part"
    try:
        result = primitive.execute(robot=robot, target=Pose(position=TARGET))
    except Exception as error:
        _fail(component, f"a blocked move raised {type(error).__name__}: {error} (return a failed PrimitiveResult)")
    if result.success or result.failure != "blocked":
        _fail(component, f"a blocked move: expected success=False with the robot's failure 'blocked', got "
                         f"success={result.success}, failure={result.failure!r}")


def check_primitive_rejects_bad_input(component: Component) -> None:
    """A target that is not a Pose, or an arm without a planner, is an InputError."""
    primitive = as_role(component, MotionPrimitive, copy=True)
    _expect_input_error(component, "a numpy target",
                        lambda: primitive.execute(robot=PointGripper(), target=TARGET))  # type: ignore[arg-type]
    _expect_input_error(component, "an arm without a planner",
                        lambda: primitive.execute(robot=PointGripper(kind="arm"), target=Pose(position=TARGET)))


PRIMITIVE_CHECKS: tuple[Check, ...] = (
    check_primitive_does_its_action,
    check_primitive_reports_a_blocked_move,
    check_primitive_rejects_bad_input,
)
"""Every primitive check, in order."""
