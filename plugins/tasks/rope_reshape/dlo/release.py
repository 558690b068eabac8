"""Release point and gripper angles by projection between key-point paths (paper Sec. V-C).

Index convention: the paper numbers path points from 1, ``P = [p_1, ..., p_n]``, and projects
``p_k`` of the current path (n points) to ``p*_s`` of the target path (m points) with
``s = floor(k m / n + 1/2)``. Here indices are 0-based: 0-based ``k`` is the paper's ``k + 1``
and the returned 0-based ``s`` is the paper's ``s - 1``.

Angles are in image coordinates: the direction ``(du, dv)`` has angle ``atan2(dv, du)`` (v points
down the image, so a positive angle turns clockwise on screen). Masks and paths given to the
angle functions must use the same pixel frame; pixel ``mask[r, c]`` has centre ``(c + 0.5, r + 0.5)``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from manipipe.core.errors import InvalidInputError
from manipipe.core.validation import binary_mask, finite_array, finite_float, integer

from .path import as_path, orient_like, path_tangent

__all__ = [
    "ReleasePlan",
    "oriented_angle",
    "plan_projection_release",
    "project_release",
    "projection_index",
    "release_rotation",
    "window_line_angle",
    "wrap_angle",
]

_ISOTROPY_TOL = 1e-9


def wrap_angle(angle: float) -> float:
    """Wrap an angle in radians to (-pi, pi]."""
    a = math.remainder(finite_float("angle", angle), 2.0 * math.pi)
    if a <= -math.pi:
        a += 2.0 * math.pi
    return a


def projection_index(k: int, *, n: int, m: int) -> int:
    """Project the 0-based index ``k`` of an n-point path onto an m-point path.

    Uses the paper's 1-based rule ``s1 = floor(k1 * m / n + 1/2)`` with ``k1 = k + 1``, clamped
    to ``[1, m]``, and returns ``s1 - 1``. The rule is evaluated exactly in integers.

    Example:
        For ``n = 5, m = 9`` the indices 0..4 map to 1, 3, 4, 6, 8.

    Raises:
        InvalidInputError: Unless ``n, m >= 1`` and ``0 <= k < n``.
    """
    nn = integer("n", n, minimum=1)
    mm = integer("m", m, minimum=1)
    k1 = integer("k", k, minimum=0, below=nn) + 1
    s1 = (2 * k1 * mm + nn) // (2 * nn)
    s1 = min(max(s1, 1), mm)
    return s1 - 1


def project_release(
    current_path: ArrayLike, target_path: ArrayLike, grasp_index: int
) -> tuple[int, NDArray[np.float64]]:
    """Release point on the target for the grasp at ``current_path[grasp_index]``.

    The target is first ordered with :func:`~manipipe.plugins.tasks.rope_reshape.dlo.path.orient_like` so that its
    first point is the end closest to ``current_path[0]``.

    Returns:
        ``(release_index, release_point)``: the index into the *oriented* target path and that point.
    """
    cur = as_path(current_path, name="current_path")
    tgt = orient_like(as_path(target_path, name="target_path"), cur)
    s = projection_index(integer("grasp_index", grasp_index, minimum=0, below=len(cur)), n=len(cur), m=len(tgt))
    return s, tgt[s].copy()


def _bounds(bounds: Sequence[int], shape: tuple[int, ...], name: str) -> tuple[int, int, int, int]:
    try:
        v0, v1, u0, u1 = (int(b) for b in bounds)
        ok = all(not isinstance(b, bool) and isinstance(b, numbers.Integral) for b in bounds)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name}: expected (v0, v1, u0, u1) integers, got {bounds!r}") from exc
    if not ok or not (0 <= v0 < v1 <= shape[0] and 0 <= u0 < u1 <= shape[1]):
        raise InvalidInputError(
            f"{name}: expected (v0, v1, u0, u1) with 0 <= v0 < v1 <= {shape[0]} and "
            f"0 <= u0 < u1 <= {shape[1]}, got {tuple(bounds)!r}"
        )
    return v0, v1, u0, u1


def window_line_angle(mask: ArrayLike, bounds: Sequence[int]) -> float | None:
    """Orientation of the mask pixels inside a window, by a total-least-squares line fit.

    The fit is the principal axis (PCA) of the centres of the non-zero pixels of
    ``mask[v0:v1, u0:u1]``: ``angle = atan2(2 S_uv, S_uu - S_vv) / 2``. A line has no direction,
    so the result is in (-pi/2, pi/2].

    Args:
        mask: (h, w) mask; non-zero pixels are the DLO.
        bounds: ``(v0, v1, u0, u1)`` as from :func:`~manipipe.plugins.tasks.rope_reshape.dlo.grid.cell_bounds`.

    Returns:
        The angle in radians, or None when the window holds fewer than 2 pixels or their spread is
        isotropic (no dominant direction, e.g. a filled square).
    """
    return _window_line_angle(mask, bounds, "mask", "bounds")


def _window_line_angle(mask: ArrayLike, bounds: Sequence[int], mask_name: str, bounds_name: str) -> float | None:
    m = binary_mask(mask_name, mask)
    v0, v1, u0, u1 = _bounds(bounds, m.shape, bounds_name)
    rows, cols = np.nonzero(m[v0:v1, u0:u1])
    if rows.size < 2:
        return None
    u = cols.astype(np.float64)
    v = rows.astype(np.float64)
    du = u - u.mean()
    dv = v - v.mean()
    s_uu = float(np.dot(du, du))
    s_vv = float(np.dot(dv, dv))
    s_uv = float(np.dot(du, dv))
    anisotropy = math.hypot(s_uu - s_vv, 2.0 * s_uv)
    if anisotropy <= _ISOTROPY_TOL * (s_uu + s_vv):
        return None
    angle = 0.5 * math.atan2(2.0 * s_uv, s_uu - s_vv)
    if angle <= -math.pi / 2.0:
        angle += math.pi
    return angle


def oriented_angle(angle: float, tangent: ArrayLike) -> float:
    """Resolve the pi ambiguity of a line angle with the path tangent.

    Returns ``angle`` or ``angle + pi``, whichever direction has a positive dot product with
    ``tangent`` (``angle`` itself when they are perpendicular), wrapped to (-pi, pi].
    """
    a = finite_float("angle", angle)
    t = finite_array("tangent", tangent, shape=(2,))
    if not np.any(t != 0.0):
        raise InvalidInputError(f"tangent: expected a non-zero vector, got {tangent!r}")
    if math.cos(a) * float(t[0]) + math.sin(a) * float(t[1]) < 0.0:
        a += math.pi
    return wrap_angle(a)


def release_rotation(grasp_angle: float, release_angle: float) -> float:
    """Gripper rotation between grasp and release: ``release_angle - grasp_angle`` wrapped to (-pi, pi]."""
    return wrap_angle(finite_float("release_angle", release_angle) - finite_float("grasp_angle", grasp_angle))


@dataclass(frozen=True, eq=False)
class ReleasePlan:
    """Everything needed for one release, from the projection rule.

    Attributes:
        release_index: Index into the target path oriented with ``orient_like`` (A* first).
        release_point: The release point (same units as the target path), shape (2,).
        grasp_angle: Rope direction at the grasp, in (-pi, pi], following the current path order.
        release_angle: Rope direction at the release, in (-pi, pi], following the oriented target.
        rotation: ``release_rotation(grasp_angle, release_angle)``.
    """

    release_index: int
    release_point: NDArray[np.float64]
    grasp_angle: float
    release_angle: float
    rotation: float

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ReleasePlan):
            return NotImplemented
        return (
            (self.release_index, self.grasp_angle, self.release_angle, self.rotation)
            == (other.release_index, other.grasp_angle, other.release_angle, other.rotation)
        ) and bool(np.array_equal(self.release_point, other.release_point))

    def __hash__(self) -> int:
        return hash(
            (
                self.release_index,
                self.release_point.tobytes(),
                self.grasp_angle,
                self.release_angle,
                self.rotation,
            )
        )


def _direction_angle(
    mask: ArrayLike, bounds: Sequence[int], tangent: NDArray[np.float64], mask_name: str, bounds_name: str
) -> float:
    line = _window_line_angle(mask, bounds, mask_name, bounds_name)
    if line is None:
        return wrap_angle(math.atan2(float(tangent[1]), float(tangent[0])))
    return oriented_angle(line, tangent)


def plan_projection_release(
    *,
    current_path: ArrayLike,
    target_path: ArrayLike,
    grasp_index: int,
    current_mask: ArrayLike,
    target_mask: ArrayLike,
    grasp_bounds: Sequence[int],
    release_bounds: Sequence[int],
) -> ReleasePlan:
    """Release point and angles for grasping ``current_path[grasp_index]`` (paper Sec. V-C).

    The target is oriented (A* = target end closest to A = current_path[0]), the release index
    comes from :func:`projection_index`, and each angle is the line fit of its window
    (:func:`window_line_angle`) made to agree with its path's tangent. When a window has too few
    pixels (or no dominant direction) the angle of the path tangent is used instead.

    Args:
        current_path: (n, 2) current key points, in pixels of ``current_mask``.
        target_path: (m, 2) target key points, in pixels of ``target_mask``.
        grasp_index: 0-based index of the grasped key point in ``current_path``.
        current_mask: (h, w) mask of the current shape.
        target_mask: (h, w) mask of the target shape.
        grasp_bounds: ``(v0, v1, u0, u1)`` window around the grasp (e.g. its grid cell).
        release_bounds: ``(v0, v1, u0, u1)`` window around the release point.

    Returns:
        The :class:`ReleasePlan`.
    """
    cur = as_path(current_path, name="current_path")
    tgt = orient_like(as_path(target_path, name="target_path"), cur)
    k = integer("grasp_index", grasp_index, minimum=0, below=len(cur))
    s = projection_index(k, n=len(cur), m=len(tgt))
    grasp_angle = _direction_angle(current_mask, grasp_bounds, path_tangent(cur, k), "current_mask", "grasp_bounds")
    release_angle = _direction_angle(target_mask, release_bounds, path_tangent(tgt, s), "target_mask", "release_bounds")
    return ReleasePlan(
        release_index=s,
        release_point=tgt[s].copy(),
        grasp_angle=grasp_angle,
        release_angle=release_angle,
        rotation=release_rotation(grasp_angle, release_angle),
    )
