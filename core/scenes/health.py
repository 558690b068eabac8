"""The rope scene's health criteria, shared by every backend (numpy only)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .rope_on_table import RopeOnTableConfig


def rope_fault(
    config: RopeOnTableConfig, *, vertices: NDArray[np.float64], speeds: NDArray[np.float64],
    centre: NDArray[np.float64],
) -> str | None:
    """Why a rope state is broken (a too-fast vertex, an over-stretched segment, a runaway vertex), or None.

    Args:
        config: the scene, whose ``health`` limits and rope rest length apply.
        vertices: ``(N, 3)`` rope vertices in order.
        speeds: ``(N,)`` vertex speeds (m/s).
        centre: the table centre the distance limit is measured from.
    """
    health = config.health
    fastest = int(np.argmax(speeds))
    if speeds[fastest] > health.max_speed:
        return f"rope vertex {fastest} moves at {speeds[fastest]:.3g} m/s (limit {health.max_speed:g})"
    stretch = np.linalg.norm(np.diff(vertices, axis=0), axis=1) / config.rope.segment_length
    worst = int(np.argmax(stretch))
    if stretch[worst] > health.max_stretch:
        return (f"rope segment {worst} is stretched to {stretch[worst]:.3g} x its rest length "
                f"(limit {health.max_stretch:g})")
    distance = np.linalg.norm(vertices - centre, axis=1)
    farthest = int(np.argmax(distance))
    if distance[farthest] > health.max_distance:
        return (f"rope vertex {farthest} is {distance[farthest]:.3g} m from the table centre "
                f"(limit {health.max_distance:g})")
    return None
