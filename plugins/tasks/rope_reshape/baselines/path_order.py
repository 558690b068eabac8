"""The ``path_order`` baseline: follow the current key-point path from its end point A.

The module also holds the pixel -> cell helpers the oracle shares.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from manipipe.core.config import ComponentConfig
from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces.policy import GraspPolicy
from manipipe.core.spaces import DiscreteSpace
from manipipe.core.types import State

from ..config import PathOrderConfig
from ..dlo.grid import cell_of_pixel
from ..dlo.path import orient_like
from ..dlo.release import projection_index
from ..dlo.state import CELL_CURRENT_ONLY
from ..state import RopeState
from .random_free_point import free_point_action, grid_values

if TYPE_CHECKING:
    from manipipe.core.testing.examples import ContractExamples

__all__ = ["PathOrderPolicy", "image_size_of", "pixel_actions", "pixel_points"]

FloatArray = NDArray[np.float64]


def image_size_of(state: RopeState, fallback: tuple[int, int] | None, *, owner: str) -> tuple[int, int]:
    """``(height, width)`` of the image the state's key points are in.

    Taken from ``state.camera``, else the shape of ``current_mask`` or ``target_mask``, else
    ``fallback`` (a ``(width, height)`` from the config).

    Raises:
        InvalidInputError: When none of them is there.
    """
    if state.camera is not None:
        return int(state.camera.height), int(state.camera.width)
    for mask in (state.current_mask, state.target_mask):
        if mask is not None and np.ndim(mask) == 2:
            shape = np.shape(mask)
            return int(shape[0]), int(shape[1])
    if fallback is not None:
        return int(fallback[1]), int(fallback[0])
    raise InvalidInputError(
        f"{owner}: cannot map key points to grid cells: the state has no camera and no mask to take the "
        "image size from; set params.image_size: [width, height]"
    )


def pixel_points(name: str, points: ArrayLike, *, owner: str) -> FloatArray:
    """``points`` as a float ``(n, 2)`` array of finite pixel coordinates (``n`` may be 0)."""
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2 or not np.all(np.isfinite(arr)):
        raise InvalidInputError(
            f"{owner}: {name} must be an (n, 2) array of finite pixels, got shape {arr.shape}"
        )
    return arr


def pixel_actions(points: FloatArray, *, height: int, width: int, space: DiscreteSpace) -> NDArray[np.int64]:
    """The row-major action of the grid cell holding each pixel point (points outside are clipped)."""
    shape = cast(tuple[int, int], space.shape)
    rows, cols = shape
    out = np.empty(len(points), dtype=np.int64)
    for k, (u, v) in enumerate(points):
        i, j = cell_of_pixel(float(u), float(v), height=height, width=width, rows=rows, cols=cols)
        out[k] = i * cols + j
    return out


class PathOrderPolicy(GraspPolicy):
    """Grasp along the current path in order, from its first point A.

    Rule: the cell of the first key point whose cell is free (``s == 2``, not overlapped); if every
    key point's cell is overlapped, the cell of the first key point whose projected target point
    ``p*_s`` (``s = projection_index(k)``, target oriented like the current path) lies in another
    cell; if there is none either, or the state has no current path, the ``random_free_point`` rule.
    """

    Config: ClassVar[type[ComponentConfig]] = PathOrderConfig
    learns: ClassVar[bool] = False

    @classmethod
    def contract_examples(cls, rng: np.random.Generator) -> ContractExamples:
        """The rope examples the contract-test kit feeds this class (see :mod:`..contract_examples`)."""
        from ..contract_examples import rope_contract_examples

        return rope_contract_examples(rng)

    def _act(self, state: State, *, rng: np.random.Generator, explore: bool) -> int:
        owner = self.registry_name
        values = grid_values(state, self.action_space, owner=owner)
        if not isinstance(state, RopeState) or state.current_path is None or len(state.current_path) == 0:
            return free_point_action(values, rng)
        config = cast(PathOrderConfig, self.config)
        height, width = image_size_of(state, config.image_size, owner=owner)
        current = pixel_points("current_path", state.current_path, owner=owner)
        actions = pixel_actions(current, height=height, width=width, space=self.action_space)
        flat = values.reshape(-1)
        free = np.flatnonzero(flat[actions] == CELL_CURRENT_ONLY)
        if free.size:
            return int(actions[free[0]])
        target = pixel_points("target_path", state.target_path, owner=owner)
        if len(target):
            if len(current) >= 2 and len(target) >= 2:
                target = orient_like(target, current)
            n, m = len(current), len(target)
            projected = target[[projection_index(k, n=n, m=m) for k in range(n)]]
            target_actions = pixel_actions(projected, height=height, width=width, space=self.action_space)
            moved = np.flatnonzero(target_actions != actions)
            if moved.size:
                return int(actions[moved[0]])
        return free_point_action(values, rng)
