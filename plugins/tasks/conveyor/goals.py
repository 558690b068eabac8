"""The conveyor task's goals: one condition (object class, belt speed, lateral alignment) per episode."""

from __future__ import annotations

from dataclasses import dataclass

from manipipe.core.types import Goal

__all__ = ["ConveyorGoal"]


@dataclass(frozen=True, kw_only=True)
class ConveyorGoal(Goal):
    """Pick the object of class ``shape`` riding at ``speed`` in lane ``alignment`` and place it in the bin.

    ``best_pre_pick`` / ``best_pick`` are the hand-marked best actions of the condition (the task marks
    them; -1 when unmarked): the ``conveyor_oracle`` takes them, the ``negative_bonus`` reward pays for them.
    """

    shape: str
    speed: str
    alignment: str
    best_pre_pick: int = -1
    best_pick: int = -1
