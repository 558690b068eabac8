"""Params of the motion primitives that live in core (pydantic only, imported at registration)."""

from __future__ import annotations

from pydantic import Field

from ..config import ComponentConfig


class PrimitiveConfig(ComponentConfig):
    """Params of the ``pick``, ``drop``, ``place`` and ``move`` primitives."""

    approach_height: float = Field(0.05, gt=0.0, le=0.5, description="z' (m): approach offset above the target.")
    clearance: float = Field(
        0.004, ge=0.0, le=0.05, description="Height (m) above the table the fingers stop at when descending."
    )
