"""Gymnasium environment ``manipipe/RopeReshape-v0``: the rope pipeline with the grasp cell as the action.

Observation: the state grid ``s = 2 M_t + M*`` (``uint8``, values 0..3, shape ``(rows, cols)``).
Action: the grasp cell, ``Discrete(rows * cols)`` (row-major). Everything else in a decision
step (perception, grasp point, projection release, pick and drop, settle, Eq. 3 reward) is the
spec's pipeline. ``info`` has :class:`~manipipe.core.gym_env.PipelineEnv`'s keys (rho, ``is_success``,
``action_mask``: the cells showing rope, ...) and ``reward_rho_before``; ``gym.make`` wraps it in
``TimeLimit`` at the task's ``max_steps``.
"""

from __future__ import annotations

from typing import Any

from manipipe.core.episode import StepRecord
from manipipe.core.gym_env import PipelineEnv, make

__all__ = ["RopeReshapeEnv", "make_env"]


class RopeReshapeEnv(PipelineEnv):
    """The rope-reshaping pipeline of a spec as a Gymnasium environment (``info["rho"]`` is the overlap score)."""

    def _step_info(self, record: StepRecord | None) -> dict[str, Any]:
        info = super()._step_info(record)
        info["reward_rho_before"] = None if record is None else record.metrics.get("rho_before")
        return info


def make_env(**kwargs: Any) -> Any:
    """The entry point of ``manipipe/RopeReshape-v0``: the environment in ``TimeLimit`` at the task's ``max_steps``."""
    return make(RopeReshapeEnv, **kwargs)
