"""The conveyor task's decision state: the paper's tuple (Sec. IV-A), discretised, plus what the controller needs."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from manipipe.core.types import GroundTruth, State

from .goals import ConveyorGoal

__all__ = ["FIELDS", "PHASES", "TERMINAL", "ConveyorState"]

PHASES = ("pre_pick", "pick", "placed", "grasped", "failed")
"""The phase codes of ``values[0]``: the two decisions, then the three ends (placed; grasped but not placed;
failed). The initial phase (waiting for the sensors' signal) and the place phase are no decision: the
task runs them (:meth:`start_episode`, the end of a pick)."""
TERMINAL = ("placed", "grasped", "failed")
FIELDS = ("phase", "coordinate", "shape", "speed", "alignment")
"""``values``: phase code; pre-pick coordinate reached (0 none, else 1 + its index: it fixes the path
that led there); the object's shape (the grasp-pose set G is a function of it), speed and alignment
classes (3 = unknown: nothing perceived)."""
UNKNOWN = 3


@dataclass(frozen=True, kw_only=True)
class ConveyorState(State):
    """``values`` is the discrete tuple :data:`FIELDS` (all a learner sees); the rest is for the task and oracles.

    Attributes:
        phase: the phase's name (:data:`PHASES`).
        time: the simulated time of the observation it was made from (s).
        estimates: the perception's continuous estimates (speed, lateral position, centre time, ...),
            from the sensors only: the robot controller times the grasp with them.
        controller: what the robot's controller reported (phase, coordinate, outcome, failure).
        goal: the episode's condition (privileged: for rewards, oracles and evaluation).
        ground_truth: privileged simulator state (object poses, belt speed).
    """

    phase: str
    time: float = 0.0
    estimates: Mapping[str, Any] = field(default_factory=dict)
    controller: Mapping[str, Any] = field(default_factory=dict)
    goal: ConveyorGoal | None = None
    ground_truth: GroundTruth | None = None

    @property
    def terminal(self) -> bool:
        """Whether the episode is over in this state."""
        return self.phase in TERMINAL
