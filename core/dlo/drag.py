"""A kinematic model of a rope dragged on a table: follow-the-leader (numpy only).

Moving one point of a rope lying on a high-friction table moves the rest only where it is pulled
taut: walking outwards from the moved point, each next point stays where it is unless it is
farther than one segment from its predecessor, in which case it is pulled onto the segment-length
circle around it. A cheap predictor of a pick-and-drop's outcome, used by the oracle's lookahead.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..validation import finite_array, finite_float, integer

__all__ = ["follow_the_leader"]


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
