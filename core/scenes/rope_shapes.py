"""Backend-neutral initial rope shapes for the ``rope_on_table`` scene (plain numpy, seeded generators).

Every backend lays its rope along the same ``(N, 2)`` table-plane vertex positions for a reset
seed and scenario (:func:`initial_shape`), at the same heights (:func:`initial_heights`: a small
drop gap above the table, strands stacked where the rope crosses itself), so that the same reset
starts the same rope on every engine.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from manipipe.plugins.tasks.rope_reshape.dlo.path import as_path
from manipipe.plugins.tasks.rope_reshape.dlo.targets import SHAPES, target_library

from ..errors import InputError, InvalidInputError
from ..types import FloatArray, Scenario, ShapeGoal
from .rope_on_table import RopeOnTableConfig

__all__ = [
    "DROP_GAP",
    "LAYER",
    "chain_along",
    "crossing_layers",
    "initial_heights",
    "initial_shape",
    "random_rope",
    "self_crossing",
    "workspace_box",
]

DROP_GAP = 0.002
"""Initial clearance (m) between the rope and the table (or the strand below it)."""

LAYER = 2.2
"""Vertical spacing of stacked strands at a crossing, in rope radii."""

_RANDOM_TRIES = 200


def chain_along(points: FloatArray, n: int, segment: float) -> FloatArray:
    """``n`` points along a polyline whose consecutive straight-line distances are exactly ``segment``.

    Starts at the first point; a path too short for the chain is continued along its last direction.
    """
    path = as_path(points)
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
    """Dense samples, a mask of sample pairs closer than a strand's width that are not neighbours along the rope."""
    dense, arcs, segs = _dense(points, 0.5 * radius)
    gap = np.linalg.norm(dense[:, None, :] - dense[None, :, :], axis=2)
    along = np.abs(arcs[:, None] - arcs[None, :])
    close = (gap < LAYER * radius) & (along > 2.0 * LAYER * radius)
    return dense, close, arcs, segs


def self_crossing(points: FloatArray, radius: float) -> bool:
    """Whether two parts of the polyline that are not neighbours along it come closer than a strand's width."""
    return bool(np.any(_crossing_pairs(points, radius)[1]))


def crossing_layers(points: FloatArray, radius: float) -> NDArray[np.int64]:
    """Per vertex, how many strands lie under it where the rope crosses itself (0 where it does not)."""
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


def random_rope(rng: np.random.Generator, *, n: int, segment: float, radius: float,
                lo: FloatArray, hi: FloatArray) -> FloatArray:
    """A seeded smooth random rope inside the box ``[lo, hi]`` that does not cross itself.

    A random-heading walk of ``n - 1`` segments whose turning rate is a random sum of three sine
    modes; walks that do not fit the box or touch themselves are retried with gentler bends.

    Raises:
        InputError: When no walk fits (the rope is too long for the shrunk workspace).
    """
    room = hi - lo
    amplitude = float(rng.uniform(0.5, 2.0)) * math.pi
    s = (np.arange(n - 1) + 0.5) / max(n - 1, 1)
    for _ in range(_RANDOM_TRIES):
        weights = rng.normal(size=3) / np.arange(1, 4)
        phases = rng.uniform(0.0, 2.0 * math.pi, size=3)
        rate = sum(weights[j] * np.sin((j + 1) * math.pi * s + phases[j]) for j in range(3))
        turns = amplitude * rate / max(n - 1, 1)
        heading = float(rng.uniform(-math.pi, math.pi)) + np.concatenate([[0.0], np.cumsum(turns[1:])])
        steps = segment * np.stack([np.cos(heading), np.sin(heading)], axis=1)
        shape = np.vstack([np.zeros((1, 2)), np.cumsum(steps, axis=0)])
        low, extent = shape.min(axis=0), np.ptp(shape, axis=0)
        if np.all(extent <= room) and not self_crossing(shape, radius):
            offset = lo - low + rng.uniform(0.0, 1.0, size=2) * (room - extent)
            return np.asarray(shape + offset, dtype=np.float64)
        amplitude *= 0.9
    raise InputError(f"cannot lay a {segment * (n - 1):.3f} m rope inside the workspace {lo.tolist()}..{hi.tolist()}; "
                     "use a shorter rope, a smaller workspace_margin or a wider camera view")


def workspace_box(config: RopeOnTableConfig) -> tuple[FloatArray, FloatArray]:
    """The ``(lo, hi)`` corners of the table area in view, shrunk by ``workspace_margin``.

    Raises:
        InputError: When the margin leaves no room.
    """
    x0, x1, y0, y1 = config.workspace()
    margin = config.workspace_margin
    lo, hi = np.array([x0 + margin, y0 + margin]), np.array([x1 - margin, y1 - margin])
    if not np.all(lo < hi):
        raise InputError(f"workspace_margin {margin} leaves no room inside the camera's view {config.workspace()}")
    return lo, hi


def initial_shape(config: RopeOnTableConfig, rng: np.random.Generator, scenario: Scenario | None) -> FloatArray:
    """The ``(N, 2)`` table-plane vertex positions a reset lays the rope along.

    The scenario's initial shape when it has one (chained at exact segment lengths), else a
    library shape or a seeded random rope (``config.initial``) inside the workspace box.

    Raises:
        InvalidInputError: When the scenario's initial shape is not a ShapeGoal or leaves the table top.
        InputError: When no random rope fits the workspace.
    """
    rope = config.rope
    n, segment = rope.segments + 1, rope.segment_length
    if scenario is not None and scenario.initial is not None:
        if not isinstance(scenario.initial, ShapeGoal):
            raise InvalidInputError(f"scenario {scenario.name!r}: initial must be a ShapeGoal (a table-plane "
                                    f"path), got {type(scenario.initial).__name__}")
        shape = chain_along(as_path(scenario.initial.points, name="scenario.initial.points"), n, segment)
        table, (x, y) = config.table, config.camera.look_at
        lo = np.array([x - table.size_x / 2, y - table.size_y / 2])
        hi = np.array([x + table.size_x / 2, y + table.size_y / 2])
        if np.any(shape < lo) or np.any(shape > hi):
            raise InvalidInputError(f"scenario {scenario.name!r}: the initial rope leaves the table top "
                                    f"x {lo[0]:.3f}..{hi[0]:.3f}, y {lo[1]:.3f}..{hi[1]:.3f} m")
        return shape
    lo, hi = workspace_box(config)
    if config.initial == "library":
        library = target_library(rope_length=rope.length, workspace=config.workspace(),
                                 n_points=max(64, 4 * n), rng=rng, count=len(SHAPES),
                                 margin=config.workspace_margin)
        chosen = library[int(rng.integers(len(library)))]
        return chain_along(chosen.points, n, segment)
    return random_rope(rng, n=n, segment=segment, radius=rope.radius, lo=lo, hi=hi)


def initial_heights(config: RopeOnTableConfig, shape: FloatArray, *, stack: bool) -> FloatArray:
    """``(N,)`` vertex heights of a reset: ``DROP_GAP`` above the table, plus a layer per strand below (``stack``)."""
    radius = config.rope.radius
    z = np.full(len(shape), config.table.height + radius + DROP_GAP)
    if stack:
        z = z + LAYER * radius * crossing_layers(shape, radius)
    return np.asarray(z, dtype=np.float64)
