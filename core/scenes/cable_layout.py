"""Laying a cable at a reset, the same on every engine (plain numpy).

Every backend lays its cable along the ``(N, 2)`` surface-plane vertex positions the task's
layout gives (:attr:`~manipipe.core.scenes.description.SceneDescription.layout`), at the same
heights (:func:`initial_heights`: a small drop gap above the surface, strands stacked where the
cable crosses itself), so that the same reset starts the same cable on every engine.
:func:`chain_along` puts vertices at exact segment lengths along any path.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..types import FloatArray
from ..validation import finite_array
from .description import SceneDescription

__all__ = ["DROP_GAP", "LAYER", "as_polyline", "chain_along", "crossing_layers", "initial_heights", "self_crossing"]


def as_polyline(points: ArrayLike, *, name: str = "path") -> FloatArray:
    """``points`` as a new finite float64 ``(K >= 2, 2)`` array.

    Raises:
        InvalidInputError: When it is not one.
    """
    return finite_array(name, points, shape=(None, 2), min_rows=2)


DROP_GAP = 0.002
"""Initial clearance (m) between a cable and the surface (or the strand below it)."""

LAYER = 2.2
"""Vertical spacing of stacked strands at a crossing, in cable radii."""



def chain_along(points: FloatArray, n: int, segment: float) -> FloatArray:
    """``n`` points along a polyline whose consecutive straight-line distances are exactly ``segment``.

    Starts at the first point; a path too short for the chain is continued along its last direction.
    """
    path = as_polyline(points)
    out = np.empty((n, 2))
    out[0] = cur = path[0].copy()
    j, t = 0, 0.0
    tail = path[-1] - path[-2]
    for k in range(1, n):
        found = False
        while j < len(path) - 1:
            a, d = path[j], path[j + 1] - path[j]
            aa = float(d @ d)
            if aa > 0.0:
                f = a - cur
                bb, cc = 2.0 * float(f @ d), float(f @ f) - segment * segment
                disc = bb * bb - 4.0 * aa * cc
                if disc >= 0.0:
                    u = (-bb + math.sqrt(disc)) / (2.0 * aa)
                    if t - 1e-12 <= u <= 1.0:
                        cur, t, found = a + u * d, u, True
                        break
            j, t = j + 1, 0.0
        if not found:
            direction = out[k - 1] - out[k - 2] if k >= 2 else tail
            norm = float(np.linalg.norm(direction))
            if norm <= 0.0:
                direction, norm = np.array([1.0, 0.0]), 1.0
            cur = cur + segment * direction / norm
        out[k] = cur
    return out


def _dense(points: FloatArray, spacing: float) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    """Points every ``spacing`` (or closer) along a polyline, their arc lengths and segment indices."""
    pts, arcs, segs = [points[:1]], [np.zeros(1)], [np.zeros(1, dtype=np.int64)]
    s0 = 0.0
    for i in range(len(points) - 1):
        a, b = points[i], points[i + 1]
        length = float(np.linalg.norm(b - a))
        count = max(1, math.ceil(length / spacing))
        u = np.arange(1, count + 1) / count
        pts.append(a + u[:, None] * (b - a))
        arcs.append(s0 + u * length)
        segs.append(np.full(count, i, dtype=np.int64))
        s0 += length
    return np.concatenate(pts), np.concatenate(arcs), np.concatenate(segs)


def _crossing_pairs(points: FloatArray, radius: float) -> tuple[FloatArray, NDArray[np.bool_], FloatArray,
                                                                 NDArray[np.int64]]:
    """Dense samples, a mask of sample pairs closer than a strand's width that are not neighbours along the cable."""
    dense, arcs, segs = _dense(points, 0.5 * radius)
    gap = np.linalg.norm(dense[:, None, :] - dense[None, :, :], axis=2)
    along = np.abs(arcs[:, None] - arcs[None, :])
    close = (gap < LAYER * radius) & (along > 2.0 * LAYER * radius)
    return dense, close, arcs, segs


def self_crossing(points: FloatArray, radius: float) -> bool:
    """Whether two parts of the polyline that are not neighbours along it come closer than a strand's width."""
    return bool(np.any(_crossing_pairs(points, radius)[1]))


def crossing_layers(points: FloatArray, radius: float) -> NDArray[np.int64]:
    """Per vertex, how many strands lie under it where the cable crosses itself (0 where it does not)."""
    _, close, arcs, segs = _crossing_pairs(points, radius)
    layer = np.zeros(len(arcs), dtype=np.int64)
    for p in range(len(arcs)):
        below = np.flatnonzero(close[p] & (arcs < arcs[p]))
        if below.size:
            layer[p] = int(layer[below].max()) + 1
    vertex = np.zeros(len(points), dtype=np.int64)
    for q in np.flatnonzero(layer):
        p = int(q)
        s = int(segs[p])
        vertex[s] = max(vertex[s], layer[p])
        vertex[s + 1] = max(vertex[s + 1], layer[p])
    return vertex


def initial_heights(description: SceneDescription, shape: FloatArray, *, stack: bool) -> FloatArray:
    """``(N,)`` cable vertex heights of a reset: ``DROP_GAP`` above the surface, plus a layer per strand below.

    Strands are stacked only with ``stack`` (a cable that collides with itself).
    """
    assert description.cable is not None
    radius = description.cable.radius
    z = np.full(len(shape), description.surface.height + radius + DROP_GAP)
    if stack:
        z = z + LAYER * radius * crossing_layers(shape, radius)
    return np.asarray(z, dtype=np.float64)
