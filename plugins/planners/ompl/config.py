"""Parameters of the ``ompl`` planner (pydantic only: OMPL is imported when a planner is built)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from manipipe.core.config import ComponentConfig

__all__ = ["GEOMETRIC_PLANNERS", "OMPLPlannerConfig"]

GEOMETRIC_PLANNERS = ("AORRTC", "BFMT", "BITstar", "BKPIECE1", "FMT", "InformedRRTstar", "KPIECE1", "LBKPIECE1",
                      "PRM", "PRMstar", "RRT", "RRTConnect", "RRTstar", "SORRTstar")
"""The geometric planners the OMPL 2.0 Python bindings expose (``ompl.geometric``)."""

GeometricPlanner = Literal["AORRTC", "BFMT", "BITstar", "BKPIECE1", "FMT", "InformedRRTstar", "KPIECE1", "LBKPIECE1",
                           "PRM", "PRMstar", "RRT", "RRTConnect", "RRTstar", "SORRTstar"]


class OMPLPlannerConfig(ComponentConfig):
    """OMPL geometric planning in joint space with the scene's collision checker (the conveyor paper, Sec. IV-C)."""

    planner: GeometricPlanner = Field(default="RRTConnect", description="The OMPL geometric planner, by name.")
    time_limit: float = Field(default=2.0, gt=0.0, le=600.0, description="Seconds the planner may search.")
    resolution: float = Field(
        default=0.001, gt=0.0, le=0.1,
        description="State validity checking resolution, a fraction of the joint space's extent (OMPL's "
        "convention). 0.001 keeps paths from clipping obstacles (FACTS.md: 0.005 let some through).")
    range: float | None = Field(default=None, gt=0.0,
                                description="The planner's maximum motion length (rad); None: OMPL's default.")
    stop_at_first_solution: bool = Field(
        default=True, description="Return as soon as a path is found; False lets an asymptotically optimal planner "
        "(RRTstar, BITstar, ...) improve it for the whole time limit.")
    simplify: bool = Field(default=False, description="Shorten and smooth the solution (PathSimplifier); costs "
                           "more than planning itself here (FACTS.md).")
    interpolate: int | None = Field(default=None, ge=2, le=100_000,
                                    description="Resample the solution to this many states (None: as planned).")
    goal_attempts: int = Field(default=10, ge=1, le=1000,
                               description="IK solutions tried for a goal pose until one is collision-free.")
    position_tolerance: float = Field(default=1e-4, gt=0.0, le=0.05, description="IK position tolerance (m).")
    orientation_tolerance: float = Field(default=1e-3, gt=0.0, le=0.5, description="IK orientation tolerance (rad).")
    seed: int = Field(default=0, ge=0, description="Seed of OMPL's sampling and the IK restarts.")
