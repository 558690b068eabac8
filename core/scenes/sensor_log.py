"""Sampling a scene's sensors into time series, with seeded noise and dropout, the same on every engine.

A backend calls :meth:`SensorRecorder.reset` at each scene reset and :meth:`SensorRecorder.offer`
after every physics step with the simulated time and a function that reads its sensors; the
recorder reads them only when a sample is due (every ``period`` simulated seconds), corrupts the
readings as the description's :class:`~manipipe.core.scenes.description.SensorSampling` says, and
keeps the last ``history`` seconds. :meth:`SensorRecorder.series` is what observations carry.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from ..types import FloatArray, SensorSeries
from .description import RaySensor, SensorSampling

__all__ = ["SensorRecorder"]

_NOISE_STREAM = 0x5E45
"""Mixed into the reset seed: the sensors' noise stream is apart from every other draw of the reset."""


class SensorRecorder:
    """A ring buffer of ray-sensor readings sampled at a fixed period since the last reset.

    Args:
        sampling: period, history length, noise and dropout.
        sensors: the scene's ray sensors (their order is the buffer's column order).
        timestep: the engine's physics timestep (a sample is taken at the first step at or after it is due).
    """

    def __init__(self, sampling: SensorSampling, sensors: Sequence[RaySensor], *, timestep: float) -> None:
        self.sampling = sampling
        self.names = tuple(sensor.name for sensor in sensors)
        self._ranges = np.array([sensor.max_range for sensor in sensors], dtype=float)
        self._rays: dict[str, FloatArray] = {}
        for sensor in sensors:
            direction = np.asarray(sensor.direction, dtype=float)
            direction = direction / max(float(np.linalg.norm(direction)), 1e-12)
            ray = np.concatenate([np.asarray(sensor.origin, dtype=float), direction, [float(sensor.max_range)]])
            ray.setflags(write=False)
            self._rays[sensor.name] = ray
        self._period = max(float(sampling.period), float(timestep))
        self._capacity = max(2, math.ceil(sampling.history / self._period) + 1)
        self._times = np.zeros(self._capacity)
        self._values = np.zeros((self._capacity, len(self.names)))
        self._count = 0
        self._next = 0.0
        self._rng = np.random.default_rng()

    @property
    def period(self) -> float:
        """Seconds between samples (at least one physics timestep)."""
        return self._period

    def reset(self, *, seed: int, time: float = 0.0) -> None:
        """Forget every sample; the noise is drawn from ``seed`` (the scene reset's) from now on."""
        self._count = 0
        self._next = float(time)
        self._rng = np.random.default_rng(np.random.SeedSequence([int(seed), _NOISE_STREAM]))

    def offer(self, time: float, read: Callable[[], Mapping[str, FloatArray] | FloatArray]) -> None:
        """Take a sample at simulated ``time`` if one is due, reading the sensors with ``read``.

        ``read`` returns each sensor's reading by name, or all of them as one array in :attr:`names` order.
        """
        if time + 1e-9 < self._next:
            return
        readings = read()
        if isinstance(readings, np.ndarray):
            raw = np.asarray(readings, dtype=float).reshape(len(self.names))
        else:
            raw = np.array([float(np.asarray(readings[name]).reshape(-1)[0]) for name in self.names], dtype=float)
        self._store(time, self._corrupt(raw))
        self._next += self._period * max(1, math.floor((time - self._next) / self._period + 1e-9) + 1)

    def _corrupt(self, raw: FloatArray) -> FloatArray:
        """Noise on what is seen (clipped to the range), then dropout (a lost reading reads -1)."""
        values = raw.copy()
        sampling = self.sampling
        seen = values >= 0.0
        if sampling.noise_std > 0.0:
            noisy = values + self._rng.normal(0.0, sampling.noise_std, size=values.shape)
            values = np.where(seen, np.clip(noisy, 0.0, self._ranges), values)
        if sampling.dropout > 0.0:
            values = np.where(self._rng.random(values.shape) < sampling.dropout, -1.0, values)
        return values

    def _store(self, time: float, values: FloatArray) -> None:
        slot = self._count % self._capacity
        self._times[slot] = time
        self._values[slot] = values
        self._count += 1

    def series(self) -> SensorSeries:
        """The samples kept, oldest first."""
        kept = min(self._count, self._capacity)
        order = (np.arange(kept) + (self._count - kept)) % self._capacity
        times = self._times[order].copy()
        return SensorSeries(times=times, values={name: self._values[order, i].copy()
                                                 for i, name in enumerate(self.names)}, rays=self._rays)
