"""Health criteria of a simulated cable, shared by every backend (numpy only)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .description import SceneDescription

__all__ = ["cable_fault"]


def cable_fault(
    description: SceneDescription, *, vertices: NDArray[np.float64], speeds: NDArray[np.float64],
    centre: NDArray[np.float64],
) -> str | None:
    """Why a cable state is broken (a too-fast vertex, an over-stretched segment, a runaway vertex), or None.

    Args:
        description: the scene, whose ``health`` limits and cable rest length apply.
        vertices: ``(N, 3)`` cable vertices in order.
        speeds: ``(N,)`` vertex speeds (m/s).
        centre: the surface centre the distance limit is measured from.
    """
    health, cable, name = description.health, description.cable, description.cable_name
    assert cable is not None
    fastest = int(np.argmax(speeds))
    if speeds[fastest] > health.max_speed:
        return f"{name} vertex {fastest} moves at {speeds[fastest]:.3g} m/s (limit {health.max_speed:g})"
    stretch = np.linalg.norm(np.diff(vertices, axis=0), axis=1) / cable.segment_length
    worst = int(np.argmax(stretch))
    if stretch[worst] > health.max_stretch:
        return (f"{name} segment {worst} is stretched to {stretch[worst]:.3g} x its rest length "
                f"(limit {health.max_stretch:g})")
    distance = np.linalg.norm(vertices - centre, axis=1)
    farthest = int(np.argmax(distance))
    if distance[farthest] > health.max_distance:
        return (f"{name} vertex {farthest} is {distance[farthest]:.3g} m from the surface centre "
                f"(limit {health.max_distance:g})")
    return None
