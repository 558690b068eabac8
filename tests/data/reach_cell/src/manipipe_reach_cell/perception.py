"""The ``gripper_cell`` perception: where the floating gripper is, read as proprioception from the ground truth."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from manipipe.core.interfaces import Perception
from manipipe.core.types import Observation, Percept

from .config import GripperCellConfig

if TYPE_CHECKING:
    from manipipe.core.testing import ContractExamples

__all__ = ["GripperCellPerception"]

POSITION_FEATURES: tuple[str, ...] = ("x", "y", "z", "yaw")
"""The percept's features, in the order of the gripper's configuration ``(x, y, z, yaw)``."""


class GripperCellPerception(Perception):
    """The gripper's ``(x, y, z, yaw)`` from ``observation.ground_truth.extras`` as the percept's features.

    The floating gripper's configuration is privileged simulator state, used here as a robot's
    proprioception (which a real robot has too). No image is read. Without it (no ground truth, no
    such entry, a malformed or non-finite one) the percept is not found, with the reason.
    """

    Config: ClassVar[type[GripperCellConfig]] = GripperCellConfig
    config: GripperCellConfig
    needs_image: ClassVar[bool] = False

    def _perceive(self, observation: Observation, *, rng: np.random.Generator) -> Percept:
        del rng
        key = self.config.extras_key
        truth = observation.ground_truth
        if truth is None or key not in truth.extras:
            return Percept(found=False, reason=f"the observation's ground truth has no {key!r} entry (the gripper's "
                                               "configuration)")
        try:
            configuration = np.asarray(truth.extras[key], dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            return Percept(found=False, reason=f"ground truth {key!r} is not a numeric (x, y, z, yaw)")
        if configuration.size < 2 or not np.all(np.isfinite(configuration)):
            return Percept(found=False, reason=f"ground truth {key!r} must hold finite (x, y[, z, yaw]), got "
                                               f"{configuration.tolist()}")
        features = {name: float(value) for name, value in zip(POSITION_FEATURES, configuration, strict=False)}
        return Percept(found=True, features=features)

    @classmethod
    def contract_examples(cls, rng: np.random.Generator) -> ContractExamples:
        """A scene with the gripper over the table, and one without its configuration."""
        from .contract_examples import reach_cell_examples

        return reach_cell_examples(rng)
