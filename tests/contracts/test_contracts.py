"""Every registered component passes the contract-test kit for its role (third-party ones included)."""

from __future__ import annotations

import numpy as np
import pytest

from manipipe.core.interfaces import GraspPolicy, MotionPrimitive, Perception, Planner
from manipipe.core.spaces import DiscreteSpace
from manipipe.core.testing import ContractError, check_component, parametrize_with_checks
from manipipe.core.types import Observation, Percept, PlanResult, PlanStatus, Pose, PrimitiveResult, State
from manipipe.registry import get_registry

SPACE = DiscreteSpace.grid(10, 16)


def _action_space(entry) -> DiscreteSpace:
    """A policy whose class brings its own examples is built for their action space (the conveyor's 9 actions)."""
    examples = getattr(entry.resolve(), "contract_examples", None)
    if entry.kind == "policy" and callable(examples):
        space = examples(np.random.default_rng(0)).action_space
        if space is not None:
            return space
    return SPACE


def registered_components():
    registry = get_registry()
    built = []
    for entry in registry.entries():
        if not entry.available:
            continue
        built.append(registry.build(entry.kind, entry.name, entry.contract_params, action_space=_action_space(entry)))
    return built


COMPONENTS = registered_components()


def test_every_role_of_the_foundation_is_covered():
    roles = {c.role for c in COMPONENTS}
    assert {"perception", "representation", "policy", "release", "task", "planner"} <= roles


@parametrize_with_checks(COMPONENTS)
def test_registered_component_contract(component, check):
    check(component)


class SloppyPolicy(GraspPolicy):
    def _act(self, state: State, *, rng: np.random.Generator, explore: bool) -> int:
        state.values[0, 0] = 3  # mutates its input
        return int(np.random.randint(self.action_space.n))  # global RNG


class RaisingPerception(Perception):
    """Raises on an empty scene instead of reporting it."""

    def _perceive(self, observation: Observation, *, rng: np.random.Generator) -> Percept:
        if observation.image().rgb.std() == 0:
            raise RuntimeError("nothing there")
        return Percept(found=False, reason="never finds anything")


def test_the_kit_fails_a_sloppy_policy_with_reasons():
    with pytest.raises(ContractError) as info:
        check_component(SloppyPolicy(action_space=SPACE))
    message = str(info.value)
    assert "check_has_docstring" in message
    assert "check_policy_deterministic" in message
    assert "check_policy_does_not_mutate_state" in message


def test_the_kit_fails_a_perception_that_raises():
    with pytest.raises(ContractError) as info:
        check_component(RaisingPerception())
    message = str(info.value)
    assert "check_perception_reports_nothing_found" in message and "return Percept(found=False" in message
    assert "check_perception_finds_object" in message


class StraightLinePlanner(Planner):
    """Returns the straight joint line, never checking collisions; IK by the robot."""

    def _plan(self, *, robot, start, goal, time_limit):
        if isinstance(goal, Pose):
            goal = robot.inverse_kinematics(goal, seed=start)
            if goal is None:
                return PlanResult(status=PlanStatus.NO_IK_SOLUTION)
        return PlanResult(status=PlanStatus.SOLVED, path=np.stack([start, goal]))


def test_the_kit_fails_a_planner_that_ignores_collisions():
    with pytest.raises(ContractError) as info:
        check_component(StraightLinePlanner())
    message = str(info.value)
    assert "check_planner_goes_round_an_obstacle_or_says_blocked" in message and "collides" in message
    assert "check_planner_reports_an_invalid_start" not in message  # the Planner base class refuses such a start
    assert "check_planner_reports_an_invalid_goal" in message
    assert "check_planner_stops_at_its_time_limit" in message
    assert "check_planner_joins_start_and_goal" not in message


class CarelessPick(MotionPrimitive):
    """Closes wherever it is, calls every grasp a success and raises when a move fails."""

    action = "pick"

    def _execute(self, *, robot, target, planner):
        moved = robot.move_to(target, linear=True)
        if not moved.success:
            raise RuntimeError(moved.message)
        robot.close_gripper()
        return PrimitiveResult(success=True)


def test_the_kit_fails_a_careless_pick():
    with pytest.raises(ContractError) as info:
        check_component(CarelessPick())
    message = str(info.value)
    assert "check_primitive_does_its_action" in message and "left the part on the table" in message
    assert "check_primitive_reports_a_blocked_move" in message and "raised RuntimeError" in message
    assert "check_primitive_rejects_bad_input" not in message  # the base class checks the inputs
