"""The rope task's decision state: the Eq. 1 grid plus what the grasp and release rules need."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from manipipe.core.camera import CameraModel
from manipipe.core.types import BoolArray, FloatArray, GroundTruth, ShapeGoal, State

from .dlo.state import overlap_score

__all__ = ["RopeState"]


@dataclass(frozen=True, kw_only=True)
class RopeState(State):
    """The rope task's state: ``values`` is ``s = 2 M_t + M*`` plus what the decision process needs.

    Attributes:
        current_grid: ``M_t``, the current shape's spatial grid (0/1).
        target_grid: ``M*``, the target's spatial grid (0/1).
        current_path: ordered key points of the current shape in pixels (None if perception failed).
        target_path: ordered key points of the target in pixels, oriented so that its first point
            A* is the target end closest to A, the current path's first point.
        current_mask / target_mask: full-resolution masks in the camera image.
        camera: the camera that took the image (pixel <-> table plane).
        table_height: ``z*``, the height of the table plane.
        goal: the goal the target came from.
        ground_truth: privileged simulator state (oracle and evaluation only).
        target_world: the target path on the table plane (metres), oriented like ``target_path``.
        true_values: ``2 M_t + M*`` of the simulator's masks (the rope's now, and in the collected
            target), privileged, for scoring success on the truth; None without them.
    """

    current_grid: NDArray[np.uint8]
    target_grid: NDArray[np.uint8]
    current_path: FloatArray | None
    target_path: FloatArray
    current_mask: BoolArray | None = None
    target_mask: BoolArray | None = None
    camera: CameraModel | None = None
    table_height: float = 0.0
    goal: ShapeGoal | None = None
    ground_truth: GroundTruth | None = None
    target_world: FloatArray | None = None
    true_values: NDArray[np.uint8] | None = None

    @property
    def overlap(self) -> float:
        """The overlap score rho of this state."""
        return overlap_score(self.values)
