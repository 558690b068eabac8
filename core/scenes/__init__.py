"""Backend-neutral scene descriptions every simulator backend builds from."""

from .rope_on_table import (
    AppearanceConfig,
    CameraConfig,
    GripperConfig,
    HealthConfig,
    LightingConfig,
    RopeConfig,
    RopeOnTableConfig,
    SettleConfig,
    TableConfig,
)

__all__ = [
    "AppearanceConfig",
    "CameraConfig",
    "GripperConfig",
    "HealthConfig",
    "LightingConfig",
    "RopeConfig",
    "RopeOnTableConfig",
    "SettleConfig",
    "TableConfig",
]
