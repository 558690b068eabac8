"""What the proximity beams tell about an object that passed them (the robot controller's and perception's).

From a :class:`~manipipe.core.types.SensorSeries` alone (no ground truth):

- the horizontal *gate* beams (sorted upstream first) give the speed: their distance apart over
  the time between the object's leading edges breaking them (and between its trailing edges);
- the row of downward beams gives the footprint: which beams see the object and for how long
  (with the speed, its extent along the belt), the lateral position (the centroid of the beams
  weighted by how long each saw it), the time its centre passed the row (the middle of the
  window), and the height profile (the top's height, and how flat it is: the fraction of hits
  within 5 mm of the top, near 1 for a cuboid or an upright cylinder, lower for a sphere).

Dropout is bridged: a beam counts as seeing the object through gaps of up to ``bridge`` samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from manipipe.core.types import FloatArray, SensorSeries

__all__ = ["Passage", "detect_passage", "seen_mask"]

_FLAT = 0.005
"""Hits within this distance (m) of the top count as the top (flatness)."""


@dataclass(frozen=True, kw_only=True)
class Passage:
    """An object seen passing the beams.

    Attributes:
        speed: along the belt (m/s).
        lateral: y of its centre (m).
        centre_time: when its centre passed the downward row (s).
        array_x: x of the downward row (m).
        top: z of its highest point (m).
        flatness: fraction of the footprint's hits within 5 mm of the top.
        length: footprint extent along the belt (m).
        width: footprint extent across the belt (beams that saw it x spacing, m).
        complete: whether it has left the downward row (every estimate is final).
    """

    speed: float
    lateral: float
    centre_time: float
    array_x: float
    top: float
    flatness: float
    length: float
    width: float
    complete: bool

    def position(self, time: float) -> float:
        """X of the object's centre at ``time`` if it keeps riding the belt."""
        return self.array_x + self.speed * (time - self.centre_time)

    def arrival(self, x: float) -> float:
        """When the object's centre reaches ``x``."""
        return self.centre_time + (x - self.array_x) / max(self.speed, 1e-6)


def seen_mask(values: FloatArray, *, bridge: int) -> NDArray[np.bool_]:
    """Where a beam sees something, with gaps of at most ``bridge`` samples (lost readings) filled."""
    seen = np.asarray(values) >= 0.0
    if bridge <= 0 or seen.sum() == 0:
        return seen
    index = np.flatnonzero(seen)
    filled = seen.copy()
    gaps = np.flatnonzero(np.diff(index) - 1 <= bridge)
    for g in gaps:
        filled[index[g]:index[g + 1] + 1] = True
    return filled


def _edges(seen: NDArray[np.bool_], times: FloatArray, min_samples: int) -> tuple[float, float] | None:
    """Times of the first run of at least ``min_samples`` seen samples: its first and last sample."""
    runs = np.flatnonzero(np.diff(np.concatenate([[0], seen.astype(np.int8), [0]])))
    for start, stop in zip(runs[::2], runs[1::2], strict=True):
        if stop - start >= min_samples:
            return float(times[start]), float(times[stop - 1]) if stop < len(times) else float("nan")
    return None


def detect_passage(series: SensorSeries | None, *, min_samples: int = 3, bridge: int = 4) -> Passage | None:
    """The object that passed the gate and the downward row, or None when the beams have not both seen one.

    Args:
        series: the scene's sensor history (with each ray's geometry).
        min_samples: consecutive samples a beam must see something for it to count.
        bridge: lost readings bridged within a run.
    """
    if series is None or len(series) < 2 or not series.rays:
        return None
    times = np.asarray(series.times, dtype=float)
    rays = {name: np.asarray(ray, dtype=float) for name, ray in series.rays.items() if name in series.values}
    gate = sorted((name for name, ray in rays.items() if abs(ray[5]) < 0.5), key=lambda n: rays[n][0])
    row = sorted((name for name, ray in rays.items() if ray[5] < -0.5), key=lambda n: rays[n][1])
    if len(gate) < 2 or not row:
        return None
    edges = [_edges(seen_mask(series.values[name], bridge=bridge), times, min_samples) for name in gate[:2]]
    if edges[0] is None or edges[1] is None:
        return None
    gap = float(rays[gate[1]][0] - rays[gate[0]][0])
    speeds = [gap / (b - a) for a, b in ((edges[0][0], edges[1][0]), (edges[0][1], edges[1][1]))
              if np.isfinite(a) and np.isfinite(b) and b - a > 1e-6]
    if not speeds:
        return None
    speed = float(np.mean(speeds))
    masks = np.stack([seen_mask(series.values[name], bridge=bridge) for name in row])
    counts = masks.sum(axis=1)
    beams = counts >= min_samples
    if not beams.any():
        return None
    masks = masks & beams[:, None]
    any_seen = masks.any(axis=0)
    index = np.flatnonzero(any_seen)
    first, last = int(index[0]), int(index[-1])
    complete = last < len(times) - 1 - bridge
    y = np.array([rays[name][1] for name in row])
    spacing = float(np.median(np.diff(y))) if len(y) > 1 else 0.0
    weights = counts * beams
    lateral = float(np.sum(y * weights) / np.sum(weights))
    tops = np.full(masks.shape, -np.inf)
    for i, name in enumerate(row):
        values = np.asarray(series.values[name], dtype=float)
        hit = values >= 0.0
        tops[i, hit & masks[i]] = rays[name][2] + rays[name][5] * values[hit & masks[i]]
    finite = np.isfinite(tops)
    top = float(tops[finite].max()) if finite.any() else float("nan")
    flatness = float(np.mean(tops[finite] > top - _FLAT)) if finite.any() else 0.0
    return Passage(speed=speed, lateral=lateral, centre_time=0.5 * (float(times[first]) + float(times[last])),
                   array_x=float(rays[row[0]][0]), top=top, flatness=flatness,
                   length=(float(times[last]) - float(times[first])) * speed,
                   width=int(beams.sum()) * spacing, complete=bool(complete))
