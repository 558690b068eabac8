"""The base class of every component's parameters."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class ComponentConfig(BaseModel):
    """Parameters of one component, validated by pydantic.

    Unknown keys are refused (``extra="forbid"``), NaN and infinities are refused where a number is
    expected, and a config is immutable once built. Subclasses add fields with defaults, so that
    ``Config()`` is always a valid, documented starting point.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, validate_default=True)
