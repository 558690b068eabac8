"""Parameters of the ``ik`` planner (pydantic only: nothing heavy imported)."""

from __future__ import annotations

from pydantic import Field

from manipipe.core.config import ComponentConfig

__all__ = ["IKPlannerConfig"]


class IKPlannerConfig(ComponentConfig):
    """Tolerance-driven damped-least-squares IK and Cartesian straight lines (core/kinematics.py)."""

    position_tolerance: float = Field(default=1e-4, gt=0.0, le=0.05,
                                      description="IK stops when the grasp frame is this close (m).")
    orientation_tolerance: float = Field(default=1e-3, gt=0.0, le=0.5,
                                         description="... and turned this close (rad).")
    max_iterations: int = Field(default=200, ge=1, le=100_000, description="Iterations per IK descent.")
    restarts: int = Field(default=10, ge=0, le=1000,
                          description="Random restarts (within the joint limits) when a descent stalls.")
    cartesian_step: float = Field(default=0.01, gt=0.0, le=0.5,
                                  description="Waypoint spacing (m) of a Cartesian straight line.")
    max_joint_step: float = Field(default=0.25, gt=0.0, le=3.2,
                                  description="Largest joint change (rad) between neighbouring waypoints: more is "
                                  "a branch flip, not a line.")
    joint_fallback: bool = Field(
        default=True, description="When the Cartesian line to a goal pose breaks (a joint limit or a singularity on "
        "the way), go along a straight joint-space line to the goal's IK solution instead, if it is collision-free.")
    resolution: float = Field(default=0.01, gt=0.0, le=1.0,
                              description="Joint-space distance (rad) between collision checks along the path.")
    time_limit: float = Field(default=1.0, gt=0.0, le=600.0, description="Seconds before a plan gives up.")
    seed: int = Field(default=0, ge=0, description="Seed of the IK restarts (a pipeline reseeds it).")
