"""The backend-neutral scene description every simulator backend compiles, and what backends share."""

from .description import (
    ArmConfig,
    CableConfig,
    CameraConfig,
    GripperConfig,
    HealthConfig,
    LightingConfig,
    RigidObject,
    SceneDescription,
    SettleConfig,
    SurfaceConfig,
)

__all__ = [
    "ArmConfig",
    "CableConfig",
    "CameraConfig",
    "GripperConfig",
    "HealthConfig",
    "LightingConfig",
    "RigidObject",
    "SceneDescription",
    "SettleConfig",
    "SurfaceConfig",
]
