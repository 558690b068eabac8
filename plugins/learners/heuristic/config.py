"""Parameters of the generic heuristic policies (pydantic only)."""

from __future__ import annotations

from manipipe.core.config import ComponentConfig

__all__ = ["RandomConfig"]


class RandomConfig(ComponentConfig):
    """The ``random`` baseline has no parameters: it grasps a uniformly random cell."""
