"""Damped-least-squares IK and Cartesian lines (core/kinematics.py) on the real MuJoCo Panda."""

from __future__ import annotations

import numpy as np
import pytest

from manipipe.core.kinematics import cartesian_path, orientation_error, quaternion_to_matrix, slerp, solve_ik
from manipipe.core.scenes.robot_descriptions import arm_description
from manipipe.core.types import Pose

DOWN = np.array([1.0, 0.0, 0.0, 0.0])
"""The tool frame of a top-down grasp (z up, the fingers pointing down)."""


def _down(yaw: float) -> np.ndarray:
    """Top-down tool orientation turned by ``yaw`` about the world z axis."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


@pytest.fixture(scope="module")
def panda():
    from manipipe.plugins.simulators.mujoco.arm_model import MujocoArmKinematics, standalone_arm_model

    description = arm_description("panda")
    return MujocoArmKinematics(standalone_arm_model(description), description), np.array(description.home)


def test_the_jacobian_matches_finite_differences_of_forward_kinematics(panda):
    kinematics, home = panda
    q = home + 0.1
    jac = kinematics.jacobian(q)
    position, rotation = kinematics.forward(q)
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = 1e-6
        moved, turned = kinematics.forward(q + dq)
        np.testing.assert_allclose(jac[:3, i], (moved - position) / 1e-6, atol=1e-5)
        np.testing.assert_allclose(jac[3:, i], orientation_error(rotation, turned) / 1e-6, atol=1e-5)


def test_ik_reaches_top_down_targets_within_a_tenth_of_a_millimetre_inside_the_limits(panda):
    kinematics, home = panda
    rng = np.random.default_rng(0)
    limits = kinematics.joint_limits
    for _ in range(30):
        target = np.array([rng.uniform(0.3, 0.65), rng.uniform(-0.3, 0.3), rng.uniform(0.02, 0.3)])
        yaw = rng.uniform(-np.pi / 2, np.pi / 2)
        solution = solve_ik(kinematics, Pose(position=target, quaternion=_down(yaw)), seed=home, rng=rng)
        assert solution.success, solution
        reached, rotation = kinematics.forward(solution.q)
        assert np.linalg.norm(reached - target) < 1e-4
        assert np.linalg.norm(orientation_error(rotation, quaternion_to_matrix(_down(yaw)))) < 1e-3
        assert np.all(solution.q >= limits[:, 0]) and np.all(solution.q <= limits[:, 1])


def test_ik_reports_an_unreachable_target_as_a_failure(panda):
    kinematics, home = panda
    far = Pose(position=np.array([2.0, 0.0, 0.3]), quaternion=DOWN)
    solution = solve_ik(kinematics, far, seed=home, rng=np.random.default_rng(1), restarts=3)
    assert not solution.success
    assert solution.position_error > 0.5  # the arm reaches about 0.85 m
    assert solution.restarts == 3


def test_a_cartesian_descent_stays_on_its_line_with_continuous_joints(panda):
    kinematics, home = panda
    rng = np.random.default_rng(2)
    above = solve_ik(kinematics, Pose(position=np.array([0.5, 0.1, 0.25]), quaternion=DOWN), seed=home, rng=rng)
    assert above.success
    goal = Pose(position=np.array([0.5, 0.1, 0.03]), quaternion=DOWN)
    line = cartesian_path(kinematics, above.q, goal, rng=rng, step=0.01)
    assert line.failure is None and line.path is not None
    assert len(line.path) == 23  # the start and 22 waypoints 1 cm apart
    assert np.max(np.abs(np.diff(line.path, axis=0))) < 0.25
    for q in line.path:
        position, _ = kinematics.forward(q)
        assert np.linalg.norm(position[:2] - [0.5, 0.1]) < 1e-4  # on the vertical line
    np.testing.assert_allclose(kinematics.forward(line.path[-1])[0], goal.position, atol=1e-4)


def test_a_line_that_leaves_the_workspace_fails_where_it_leaves(panda):
    kinematics, home = panda
    rng = np.random.default_rng(3)
    start = solve_ik(kinematics, Pose(position=np.array([0.5, 0.0, 0.3]), quaternion=DOWN), seed=home, rng=rng)
    line = cartesian_path(kinematics, start.q, Pose(position=np.array([1.5, 0.0, 0.3]), quaternion=DOWN), rng=rng)
    assert line.path is None and line.failure in {"no_ik_solution", "discontinuous"}
    assert line.failed_at is not None and 0 < line.failed_at < len(line.waypoints)


def test_slerp_ends_at_its_endpoints_and_keeps_unit_length():
    a, b = np.array([1.0, 0.0, 0.0, 0.0]), _down(0.3)
    np.testing.assert_allclose(slerp(a, b, 0.0), a, atol=1e-12)
    np.testing.assert_allclose(slerp(a, b, 1.0), b, atol=1e-12)
    assert abs(np.linalg.norm(slerp(a, b, 0.37)) - 1.0) < 1e-12
