"""The ``proximity`` perception: the beams' time series -> speed, alignment and shape classes, and estimates.

Reads only ``observation.sensor_history`` (no camera, no ground truth): :func:`~.sensing.detect_passage`
measures the passage, then each class is the nearest prototype of :class:`~.config.ProximityConfig`:

- speed: the nearest class speed;
- alignment: the nearest lane (left +lane_offset, centre 0, right -lane_offset);
- shape: a top rounder than ``flat_threshold`` is a sphere; otherwise the class whose height is
  nearest to the top's height above the belt (cuboid or cylinder).

Nothing seen yet, or an object still under the beams, is ``found=False`` with the reason.
"""

from __future__ import annotations

from typing import ClassVar, cast

import numpy as np

from manipipe.core.config import ComponentConfig
from manipipe.core.interfaces.perception import Perception
from manipipe.core.types import Observation, Percept

from .config import ALIGNMENTS, SHAPES, SPEEDS, ProximityConfig
from .examples_mixin import ConveyorContractExamples
from .sensing import Passage, detect_passage

__all__ = ["ProximityPerception", "classify"]


def classify(passage: Passage, config: ProximityConfig) -> dict[str, float | int | str]:
    """The passage's classes (names and indices) and continuous estimates, as percept features."""
    speed = min(SPEEDS, key=lambda name: abs(config.speeds[name] - passage.speed))
    lanes = {"left": config.lane_offset, "center": 0.0, "right": -config.lane_offset}
    alignment = min(ALIGNMENTS, key=lambda name: abs(lanes[name] - passage.lateral))
    height = passage.top - config.belt_height
    if passage.flatness < config.flat_threshold:
        shape = "sphere"
    else:
        flat = [name for name in SHAPES if name != "sphere"]
        shape = min(flat, key=lambda name: abs(config.heights[name] - height))
    return {
        "speed_class": speed, "speed_index": SPEEDS.index(speed), "speed": passage.speed,
        "alignment_class": alignment, "alignment_index": ALIGNMENTS.index(alignment), "lateral": passage.lateral,
        "shape_class": shape, "shape_index": SHAPES.index(shape), "height": height, "flatness": passage.flatness,
        "length": passage.length, "width": passage.width, "centre_time": passage.centre_time,
        "array_x": passage.array_x,
    }


class ProximityPerception(ConveyorContractExamples, Perception):
    """Classifies the object that passed the proximity beams (see the module docstring)."""

    Config: ClassVar[type[ComponentConfig]] = ProximityConfig
    needs_image: ClassVar[bool] = False
    provides: ClassVar[frozenset[str]] = frozenset({"features:passage"})

    @property
    def settings(self) -> ProximityConfig:
        """The typed config."""
        return cast(ProximityConfig, self.config)

    def _perceive(self, observation: Observation, *, rng: np.random.Generator) -> Percept:
        del rng
        series = observation.sensor_history
        if series is None:
            return Percept(found=False, reason="the scene samples no sensor time series (no sensor_history)")
        passage = detect_passage(series, min_samples=self.settings.min_samples, bridge=self.settings.bridge)
        if passage is None:
            return Percept(found=False, reason="no object has passed the beams yet")
        if not passage.complete:
            return Percept(found=False, reason="an object is still passing the beams")
        return Percept(found=True, features=classify(passage, self.settings))
