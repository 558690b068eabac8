"""Exploration schedules: epsilon annealed over a number of learning steps (paper Sec. V-F)."""

from __future__ import annotations

import math
import numbers
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .errors import InvalidInputError

__all__ = ["EpsilonSchedule"]


class EpsilonSchedule(BaseModel):
    """Epsilon of an epsilon-greedy policy as a function of the learning step.

    The paper starts at 0.7 and anneals to 0.1. ``linear`` moves from ``start`` to ``end`` in
    equal steps over ``steps`` steps; ``exponential`` multiplies by a constant factor per step,
    ``start * (end / start) ** (step / steps)``. Both give exactly ``end`` from ``step >= steps``
    on. ``end`` may be above ``start`` (a rising schedule); the value never passes ``end``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, validate_default=True)

    start: float = Field(default=0.7, ge=0.0, le=1.0, description="Epsilon at step 0.")
    end: float = Field(default=0.1, ge=0.0, le=1.0, description="Epsilon from step `steps` on.")
    steps: int = Field(default=300, ge=1, description="Annealing length, in learning steps.")
    kind: Literal["linear", "exponential"] = Field(
        default="linear", description="linear: equal decrements; exponential: a constant factor per step."
    )

    @model_validator(mode="after")
    def _positive_for_exponential(self) -> EpsilonSchedule:
        if self.kind == "exponential" and (self.start <= 0.0 or self.end <= 0.0):
            raise ValueError(
                f"an exponential schedule needs start > 0 and end > 0 (got start={self.start}, "
                f"end={self.end}); use kind='linear' to anneal to or from 0"
            )
        return self

    def value(self, step: int) -> float:
        """Epsilon at learning step ``step`` (``step >= 0``).

        Raises:
            InvalidInputError: When ``step`` is not a non-negative integer.
        """
        if isinstance(step, bool) or not isinstance(step, numbers.Integral) or int(step) < 0:
            raise InvalidInputError(f"epsilon schedule: step must be an integer >= 0, got {step!r}")
        t = int(step)
        if t >= self.steps:
            return float(self.end)
        fraction = t / self.steps
        if self.kind == "linear":
            eps = self.start + (self.end - self.start) * fraction
        else:
            eps = self.start * math.pow(self.end / self.start, fraction)
        low, high = min(self.start, self.end), max(self.start, self.end)
        return float(min(max(eps, low), high))
