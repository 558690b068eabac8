"""Gymnasium environment ``manipipe/RopeReshape-v0``: the rope pipeline with the grasp cell as the action.

Observation: the state grid ``s = 2 M_t + M*`` (``uint8``, values 0..3, shape ``(rows, cols)``).
Action: the grasp cell, ``Discrete(rows * cols)`` (row-major). Everything else in a decision
step (perception, grasp point, projection release, pick and drop, settle, Eq. 3 reward) is the
spec's pipeline. ``info`` reports rho, void grasps, perception failures and simulator faults.
"""

from __future__ import annotations

from typing import Any

from manipipe.core.episode import StepRecord
from manipipe.core.gym_env import PipelineEnv

__all__ = ["RopeReshapeEnv"]


class RopeReshapeEnv(PipelineEnv):
    """The rope-reshaping pipeline of a spec as a Gymnasium environment (``info["rho"]`` is the overlap score)."""

    def _step_info(self, record: StepRecord) -> dict[str, Any]:
        info = super()._step_info(record)
        info["reward_rho_before"] = record.metrics.get("rho_before")
        return info
