"""A kinematic model of a rope dragged on a table: follow-the-leader (numpy only).

Moving one point of a rope lying on a high-friction table moves the rest only where it is pulled
taut: walking outwards from the moved point, each next point stays where it is unless it is
farther than one segment from its predecessor, in which case it is pulled onto the segment-length
circle around it. A cheap predictor of a pick-and-drop's outcome, used by the oracle's lookahead.

A simulated rope (MuJoCo's elastic rod) is stiffer in bending than that chain: the neighbours of a
moved point follow it more smoothly and farther along the rope. :func:`stiff_drag` models this by
spreading the follow-the-leader displacement along the rope with a Gaussian kernel of ``bend``
points, keeping the moved point exactly where it was put.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from manipipe.core.validation import finite_array, finite_float, integer

__all__ = ["follow_the_leader", "spread_displacement", "stiff_drag"]


def follow_the_leader(points: ArrayLike, index: int, position: ArrayLike, *, segment: float) -> NDArray[np.float64]:
    """The rope ``points`` after point ``index`` is moved to ``position`` and the rest follows where pulled.

    Args:
        points: ``(n, d)`` rope points in order (table-plane metres or pixels).
        index: the moved point.
        position: its new position, ``(d,)``.
        segment: the rest length between neighbouring points.

    Returns:
        The new ``(n, d)`` points; no neighbouring pair is farther apart than ``segment`` unless it
        already was on the side that did not move.
    """
    rope = finite_array("points", points, shape=(None, None), min_rows=1)
    k = integer("index", index, minimum=0, below=len(rope))
    target = finite_array("position", np.atleast_2d(position), shape=(1, rope.shape[1]))[0]
    length = finite_float("segment", segment, positive=True)
    out = rope.copy()
    out[k] = target
    for order in (range(k + 1, len(out)), range(k - 1, -1, -1)):
        previous = k
        for j in order:
            gap = out[j] - out[previous]
            distance = float(np.linalg.norm(gap))
            if distance > length:
                out[j] = out[previous] + gap * (length / distance)
            previous = j
    return out


def spread_displacement(displacement: ArrayLike, index: int, *, bend: float) -> NDArray[np.float64]:
    """Smooth a per-point ``displacement`` along the rope, keeping point ``index``'s own displacement exact.

    Each point's displacement becomes the Gaussian-weighted mean (width ``bend`` points, weights
    renormalised at the rope's ends) of its neighbours'; the difference this makes at ``index`` is
    then added back with the same Gaussian centred on ``index``, so that point ends exactly where
    it was moved and its neighbours blend into it.

    Args:
        displacement: ``(n, d)`` displacements in rope order.
        index: the point whose displacement is kept.
        bend: the kernel width in points; ``0`` returns the displacement unchanged.

    Returns:
        The smoothed ``(n, d)`` displacements.
    """
    moves = finite_array("displacement", displacement, shape=(None, None), min_rows=1)
    k = integer("index", index, minimum=0, below=len(moves))
    width = finite_float("bend", bend, minimum=0.0)
    if width == 0.0 or len(moves) == 1:
        return moves.copy()
    offsets = np.arange(len(moves), dtype=np.float64)
    weights = np.exp(-0.5 * ((offsets[:, None] - offsets[None, :]) / width) ** 2)
    smooth = (weights / weights.sum(axis=1, keepdims=True)) @ moves
    smooth += np.outer(np.exp(-0.5 * ((offsets - k) / width) ** 2), moves[k] - smooth[k])
    smooth[k] = moves[k]
    return np.asarray(smooth, dtype=np.float64)


def stiff_drag(
    points: ArrayLike, index: int, position: ArrayLike, *, segment: float, bend: float
) -> NDArray[np.float64]:
    """:func:`follow_the_leader` with its displacement spread along the rope (:func:`spread_displacement`).

    Args:
        points: ``(n, d)`` rope points in order.
        index: the moved point.
        position: its new position, ``(d,)``.
        segment: the rest length between neighbouring points.
        bend: the kernel width in points (``0``: plain follow-the-leader).

    Returns:
        The new ``(n, d)`` points; point ``index`` is at ``position``.
    """
    rope = finite_array("points", points, shape=(None, None), min_rows=1)
    moved = follow_the_leader(rope, index, position, segment=segment)
    return np.asarray(rope + spread_displacement(moved - rope, index, bend=bend), dtype=np.float64)
