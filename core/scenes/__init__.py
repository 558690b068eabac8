"""The backend-neutral scene description every simulator backend compiles, and what backends share."""

from .description import (
    ArmConfig,
    Belt,
    CableConfig,
    CameraConfig,
    GripperConfig,
    HealthConfig,
    LightingConfig,
    RaySensor,
    RigidObject,
    SceneDescription,
    SettleConfig,
    SurfaceConfig,
)

__all__ = [
    "ArmConfig",
    "Belt",
    "CableConfig",
    "CameraConfig",
    "GripperConfig",
    "HealthConfig",
    "LightingConfig",
    "RaySensor",
    "RigidObject",
    "SceneDescription",
    "SettleConfig",
    "SurfaceConfig",
]
