"""Key-point paths (paper Sec. V-B.1): sorted lists of 2-D points along a DLO.

A path is an ``(n, 2)`` float array, ``n >= 2``, in any unit (pixels or metres). The first point
is the end point ``A`` and the last one ``B``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from manipipe.core.errors import InvalidInputError
from manipipe.core.validation import finite_array, finite_float, integer

__all__ = [
    "as_path",
    "nearest_path_index",
    "orient_like",
    "path_endpoints",
    "path_length",
    "path_tangent",
    "resample_path",
    "scale_to_length",
    "self_crossings",
]


def as_path(points: ArrayLike, *, name: str = "points") -> NDArray[np.float64]:
    """Validate and convert a path to a new float64 ``(n, 2)`` array.

    Raises:
        InvalidInputError: Unless ``points`` is an (n, 2) array of finite numbers with n >= 2.
    """
    return finite_array(name, points, shape=(None, 2), min_rows=2)


def _segment_lengths(path: NDArray[np.float64]) -> NDArray[np.float64]:
    d = np.diff(path, axis=0)
    return np.hypot(d[:, 0], d[:, 1])


def path_length(points: ArrayLike) -> float:
    """Total length of the polyline (sum of segment lengths)."""
    return float(np.sum(_segment_lengths(as_path(points))))


def resample_path(points: ArrayLike, n: int) -> NDArray[np.float64]:
    """Resample a polyline to ``n`` points uniformly spaced in arc length along it.

    Both end points are kept exactly. Zero-length segments are ignored.

    Raises:
        InvalidInputError: On a bad path, ``n < 2`` or a path of zero length.
    """
    path = as_path(points)
    count = integer("n", n, minimum=2)
    seg = _segment_lengths(path)
    keep = np.concatenate([[True], seg > 0.0])
    path_k = path[keep]
    s = np.concatenate([[0.0], np.cumsum(seg[seg > 0.0])])
    total = float(s[-1])
    if total <= 0.0:
        raise InvalidInputError("points: expected a path of positive length, all points coincide")
    targets = np.linspace(0.0, total, count)
    out = np.stack([np.interp(targets, s, path_k[:, 0]), np.interp(targets, s, path_k[:, 1])], axis=1)
    out[0] = path[0]
    out[-1] = path[-1]
    return out


def path_endpoints(points: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The end points ``(A, B)`` = (first point, last point), as copies."""
    path = as_path(points)
    return path[0].copy(), path[-1].copy()


def orient_like(target: ArrayLike, current: ArrayLike) -> NDArray[np.float64]:
    """Order the target path so that its first point is ``A*``, the target end closest to ``A``.

    ``A = current[0]`` (paper Sec. V-C). On a tie the original order is kept.

    Returns:
        A copy of ``target``, reversed when its last point is strictly closer to ``A``.
    """
    tgt = as_path(target, name="target")
    cur = as_path(current, name="current")
    a = cur[0]
    d_first = float(np.hypot(*(tgt[0] - a)))
    d_last = float(np.hypot(*(tgt[-1] - a)))
    if d_last < d_first:
        return tgt[::-1].copy()
    return tgt


def nearest_path_index(path: ArrayLike, point: ArrayLike) -> int:
    """Index of the path vertex closest to ``point`` (the first one on a tie)."""
    p = as_path(path, name="path")
    q = finite_array("point", point, shape=(2,))
    d = p - q
    return int(np.argmin(d[:, 0] ** 2 + d[:, 1] ** 2))


def path_tangent(path: ArrayLike, index: int) -> NDArray[np.float64]:
    """Unit tangent at vertex ``index``, pointing along the path order (from A to B).

    Uses ``p[index+1] - p[index-1]`` (one-sided at the end points). When that difference is
    zero, the nearest neighbours with a non-zero difference are used.

    Raises:
        InvalidInputError: On a bad index, or when the path has zero length.
    """
    p = as_path(path, name="path")
    n = len(p)
    k = integer("index", index, minimum=0, below=n)
    for reach in range(1, n):
        lo = max(k - reach, 0)
        hi = min(k + reach, n - 1)
        d = p[hi] - p[lo]
        norm = math.hypot(float(d[0]), float(d[1]))
        if norm > 0.0:
            return np.asarray(d / norm, dtype=np.float64)
    raise InvalidInputError("path: expected a path of positive length, all points coincide")


def scale_to_length(points: ArrayLike, length: float) -> NDArray[np.float64]:
    """Scale a path about its first point so that its polyline length is ``length``.

    Raises:
        InvalidInputError: On a bad path, a non-positive length or a zero-length path.
    """
    path = as_path(points)
    target = finite_float("length", length, positive=True)
    current = float(np.sum(_segment_lengths(path)))
    if current <= 0.0:
        raise InvalidInputError("points: expected a path of positive length, all points coincide")
    return np.asarray(path[0] + (path - path[0]) * (target / current), dtype=np.float64)


def self_crossings(points: ArrayLike) -> int:
    """How many pairs of non-adjacent segments of the polyline properly cross each other.

    A rope lying across itself (a loop or a knot seen from above) has at least one; used to tell a
    tangled rope from one that is merely far from its target.
    """
    path = as_path(points)
    a, b = path[:-1], path[1:]

    def orient(p: NDArray[np.float64], q: NDArray[np.float64], r: NDArray[np.float64]) -> NDArray[np.float64]:
        value = (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])
        return np.where(np.abs(value) <= 1e-12, 0.0, value)

    p1, p2 = a[:, None, :], b[:, None, :]
    q1, q2 = a[None, :, :], b[None, :, :]
    crossing = (orient(p1, p2, q1) * orient(p1, p2, q2) < 0) & (orient(q1, q2, p1) * orient(q1, q2, p2) < 0)
    return int(np.triu(crossing, k=2).sum())
