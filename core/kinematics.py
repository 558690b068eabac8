"""Numerical inverse kinematics and Cartesian straight-line paths for any arm with FK and a Jacobian.

Engine-agnostic: a backend supplies a :class:`KinematicModel` (forward kinematics and the
geometric Jacobian of the grasp frame, e.g. MuJoCo's ``mj_jacSite`` on a private ``MjData`` or a
PyBullet kinematic twin), and :func:`solve_ik` iterates damped least squares until the position
and orientation errors are below their tolerances (not a fixed iteration count: pybullet's
defaults stop centimetres short), keeping every joint inside its limits, restarting from seeded
random configurations when a solve stalls. :func:`cartesian_path` solves IK at waypoints along a
straight line (position linear, orientation slerped), each seeded by the previous solution, and
refuses a path whose joints jump between neighbouring waypoints (a branch flip is not a line).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .types import FloatArray, Pose

__all__ = [
    "CartesianPath",
    "IKSolution",
    "KinematicModel",
    "cartesian_path",
    "matrix_to_quaternion",
    "numerical_jacobian",
    "orientation_error",
    "quaternion_to_matrix",
    "slerp",
    "solve_ik",
]


class KinematicModel(Protocol):
    """Forward kinematics and the Jacobian of an arm's grasp frame."""

    @property
    def joint_limits(self) -> FloatArray:
        """``(dof, 2)`` lower and upper joint bounds."""
        ...

    def forward(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Grasp-frame position ``(3,)`` and rotation matrix ``(3, 3)`` at configuration ``q``."""
        ...

    def jacobian(self, q: FloatArray) -> FloatArray:
        """``(6, dof)`` geometric Jacobian at ``q``: linear rows first, then angular, in the world frame."""
        ...


@dataclass(frozen=True, kw_only=True)
class IKSolution:
    """The result of :func:`solve_ik`.

    Attributes:
        q: the best configuration found (inside the joint limits).
        position_error: metres between the grasp frame at ``q`` and the target.
        orientation_error: radians between the two orientations.
        iterations: damped-least-squares iterations spent, over all restarts.
        restarts: random restarts used after the seed's solve.
        success: whether both errors are within the tolerances.
    """

    q: FloatArray
    position_error: float
    orientation_error: float
    iterations: int
    restarts: int
    success: bool


def quaternion_to_matrix(quaternion: FloatArray) -> FloatArray:
    """The rotation matrix of a unit quaternion ``(w, x, y, z)`` (normalised first)."""
    w, x, y, z = np.asarray(quaternion, dtype=float) / float(np.linalg.norm(quaternion))
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def orientation_error(current: FloatArray, target: FloatArray) -> FloatArray:
    """The rotation vector (axis * angle, world frame) taking ``current`` to ``target`` (both 3x3)."""
    relative = target @ current.T
    cos = float(np.clip((np.trace(relative) - 1.0) / 2.0, -1.0, 1.0))
    angle = math.acos(cos)
    axis = np.array([relative[2, 1] - relative[1, 2], relative[0, 2] - relative[2, 0],
                     relative[1, 0] - relative[0, 1]])
    sin = math.sin(angle)
    if sin > 1e-6:
        return np.asarray(axis * (angle / (2.0 * sin)), dtype=float)
    if cos > 0.0:  # a tiny rotation: the skew part is the rotation vector
        return np.asarray(axis / 2.0, dtype=float)
    # About pi: the axis is the dominant column of (R + I) / 2.
    symmetric = (relative + np.eye(3)) / 2.0
    column = int(np.argmax(np.diag(symmetric)))
    direction = symmetric[:, column] / math.sqrt(max(symmetric[column, column], 1e-12))
    return np.asarray(direction * angle, dtype=float)


def slerp(a: FloatArray, b: FloatArray, t: float) -> FloatArray:
    """Spherical interpolation between unit quaternions ``a`` and ``b`` (the shorter way)."""
    qa = np.asarray(a, dtype=float) / float(np.linalg.norm(a))
    qb = np.asarray(b, dtype=float) / float(np.linalg.norm(b))
    dot = float(np.dot(qa, qb))
    if dot < 0.0:
        qb, dot = -qb, -dot
    if dot > 0.9995:
        out = qa + t * (qb - qa)
        return np.asarray(out / np.linalg.norm(out), dtype=float)
    theta = math.acos(dot)
    out = (math.sin((1.0 - t) * theta) * qa + math.sin(t * theta) * qb) / math.sin(theta)
    return np.asarray(out, dtype=float)


def numerical_jacobian(forward: Callable[[FloatArray], tuple[FloatArray, FloatArray]], q: FloatArray, *,
                       step: float = 1e-6) -> FloatArray:
    """``(6, dof)`` world-frame Jacobian of ``forward`` at ``q`` by central differences (linear, then angular).

    For engines whose own Jacobian is of another point or frame; ``2 dof`` forward evaluations.
    """
    values = np.asarray(q, dtype=float)
    jac = np.zeros((6, values.size))
    for i in range(values.size):
        dq = np.zeros(values.size)
        dq[i] = step
        p_plus, r_plus = forward(values + dq)
        p_minus, r_minus = forward(values - dq)
        jac[:3, i] = (p_plus - p_minus) / (2.0 * step)
        jac[3:, i] = orientation_error(r_minus, r_plus) / (2.0 * step)
    return jac


def _errors(model: KinematicModel, q: FloatArray, position: FloatArray,
            rotation: FloatArray) -> tuple[FloatArray, float, float]:
    current_position, current_rotation = model.forward(q)
    error = np.concatenate([position - current_position, orientation_error(current_rotation, rotation)])
    return error, float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:]))


def _descend(model: KinematicModel, q: FloatArray, position: FloatArray, rotation: FloatArray, *,
             position_tolerance: float, orientation_tolerance: float, max_iterations: int,
             damping: float, orientation_weight: float) -> tuple[FloatArray, float, float, int]:
    """Damped least squares from ``q`` with step-size control; returns (q, position error, rotation error, its)."""
    limits = model.joint_limits
    weights = np.array([1.0, 1.0, 1.0, orientation_weight, orientation_weight, orientation_weight])
    error, pos_err, rot_err = _errors(model, q, position, rotation)
    cost = float(np.sum((weights * error) ** 2))
    lam = damping
    iterations = 0
    while iterations < max_iterations and not (pos_err <= position_tolerance and rot_err <= orientation_tolerance):
        iterations += 1
        jac = weights[:, None] * model.jacobian(q)
        weighted = weights * error
        step = jac.T @ np.linalg.solve(jac @ jac.T + (lam**2) * np.eye(6), weighted)
        candidate = np.clip(q + step, limits[:, 0], limits[:, 1])
        new_error, new_pos, new_rot = _errors(model, candidate, position, rotation)
        new_cost = float(np.sum((weights * new_error) ** 2))
        if new_cost < cost:  # accept, trust the linearisation more
            q, error, pos_err, rot_err, cost = candidate, new_error, new_pos, new_rot, new_cost
            lam = max(lam * 0.5, 1e-6)
        else:  # reject, damp harder; a stall ends the descent
            lam *= 4.0
            if lam > 1e3:
                break
    return q, pos_err, rot_err, iterations


def solve_ik(
    model: KinematicModel,
    pose: Pose,
    *,
    seed: FloatArray,
    rng: np.random.Generator,
    position_tolerance: float = 1e-4,
    orientation_tolerance: float = 1e-3,
    max_iterations: int = 200,
    restarts: int = 10,
    damping: float = 1e-2,
    orientation_weight: float = 0.3,
) -> IKSolution:
    """A configuration placing the grasp frame at ``pose``, found by damped least squares.

    Starts from ``seed`` (clipped into the limits); when that descent stops outside the
    tolerances, restarts from up to ``restarts`` configurations drawn uniformly within the limits
    from ``rng``. Joint limits are respected at every iterate.

    Args:
        model: the arm's kinematics.
        pose: target grasp-frame pose.
        seed: configuration to start from (usually the current one: the solution stays near it).
        rng: generator of the random restarts.
        position_tolerance: metres.
        orientation_tolerance: radians.
        max_iterations: iterations per descent.
        restarts: random restarts after the seed's descent.
        damping: initial damping of the least-squares step (adapted per iteration).
        orientation_weight: metres per radian in the error the descent minimises.

    Returns:
        The best solution found; ``success`` says whether it is within both tolerances.
    """
    limits = model.joint_limits
    position = np.asarray(pose.position, dtype=float)
    rotation = quaternion_to_matrix(np.asarray(pose.quaternion, dtype=float))
    start = np.clip(np.asarray(seed, dtype=float), limits[:, 0], limits[:, 1])
    best: tuple[FloatArray, float, float] | None = None
    total = 0
    used = 0
    for attempt in range(restarts + 1):
        if attempt:
            used = attempt
            start = rng.uniform(limits[:, 0], limits[:, 1])
        q, pos_err, rot_err, iterations = _descend(
            model, start, position, rotation, position_tolerance=position_tolerance,
            orientation_tolerance=orientation_tolerance, max_iterations=max_iterations, damping=damping,
            orientation_weight=orientation_weight)
        total += iterations
        if best is None or pos_err + orientation_weight * rot_err < best[1] + orientation_weight * best[2]:
            best = (q, pos_err, rot_err)
        if pos_err <= position_tolerance and rot_err <= orientation_tolerance:
            break
    assert best is not None
    q, pos_err, rot_err = best
    return IKSolution(q=np.asarray(q, dtype=float), position_error=pos_err, orientation_error=rot_err,
                      iterations=total, restarts=used,
                      success=pos_err <= position_tolerance and rot_err <= orientation_tolerance)


@dataclass(frozen=True, kw_only=True)
class CartesianPath:
    """Joint configurations along a Cartesian straight line, or where and why it failed.

    Attributes:
        path: ``(K, dof)`` configurations from the start to the goal (None on failure).
        waypoints: poses the line was solved at.
        max_position_error: the worst IK position error along the line (metres).
        failure: ``no_ik_solution`` or ``discontinuous`` (a joint jumped more than allowed), or None.
        failed_at: index of the waypoint that failed.
    """

    path: FloatArray | None
    waypoints: list[Pose]
    max_position_error: float
    failure: str | None = None
    failed_at: int | None = None


def cartesian_path(
    model: KinematicModel,
    start_q: FloatArray,
    goal: Pose,
    *,
    rng: np.random.Generator,
    step: float = 0.01,
    max_joint_step: float = 0.25,
    position_tolerance: float = 1e-4,
    orientation_tolerance: float = 1e-3,
) -> CartesianPath:
    """Configurations moving the grasp frame from its pose at ``start_q`` to ``goal`` along a straight line.

    The line is cut into waypoints at most ``step`` metres apart (orientation slerped along it);
    each is solved from the previous solution without random restarts, so the joints move
    continuously; a waypoint whose solution is more than ``max_joint_step`` radians from the
    previous one in any joint fails the path as ``discontinuous``.
    """
    start_q = np.asarray(start_q, dtype=float)
    start_position, start_rotation = model.forward(start_q)
    start_quaternion = matrix_to_quaternion(start_rotation)
    goal_position = np.asarray(goal.position, dtype=float)
    count = max(1, math.ceil(float(np.linalg.norm(goal_position - start_position)) / step))
    waypoints = [Pose(position=start_position + (goal_position - start_position) * (k / count),
                      quaternion=slerp(start_quaternion, np.asarray(goal.quaternion, dtype=float), k / count))
                 for k in range(1, count + 1)]
    path = [start_q]
    worst = 0.0
    for index, waypoint in enumerate(waypoints):
        solution = solve_ik(model, waypoint, seed=path[-1], rng=rng, restarts=0,
                            position_tolerance=position_tolerance, orientation_tolerance=orientation_tolerance)
        worst = max(worst, solution.position_error)
        if not solution.success:
            return CartesianPath(path=None, waypoints=waypoints, max_position_error=worst, failure="no_ik_solution",
                                 failed_at=index)
        if float(np.max(np.abs(solution.q - path[-1]))) > max_joint_step:
            return CartesianPath(path=None, waypoints=waypoints, max_position_error=worst, failure="discontinuous",
                                 failed_at=index)
        path.append(solution.q)
    return CartesianPath(path=np.asarray(path), waypoints=waypoints, max_position_error=worst)


def matrix_to_quaternion(rotation: FloatArray) -> FloatArray:
    """The unit quaternion ``(w, x, y, z)`` of a rotation matrix (Shepperd's method)."""
    m = np.asarray(rotation, dtype=float)
    trace = float(np.trace(m))
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    out = np.asarray(q, dtype=float)
    return np.asarray(out / np.linalg.norm(out), dtype=float)
