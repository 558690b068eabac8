"""Params of the ``farthest_cell`` policy."""

from __future__ import annotations

from pydantic import Field

from manipipe.core.config import ComponentConfig


class FarthestCellConfig(ComponentConfig):
    """Params of :class:`~manipipe_farthest_cell.policy.FarthestCellPolicy`."""

    explore_probability: float = Field(0.0, ge=0.0, le=1.0, description="Chance of a random rope cell instead.")
