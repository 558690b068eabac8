"""The ``grid_path`` representation: the rope task's spatial grid matrix and key-point path (Sec. V-B)."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from manipipe.core.camera import CameraModel
from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces.representation import ShapeRepresentation
from manipipe.core.spaces import DiscreteSpace, IntegerBoxSpace
from manipipe.core.types import FloatArray, Goal, GraspTarget, Observation, Percept, ShapeGoal, State

from .config import GridPathConfig
from .dlo.grid import cell_bounds, cell_center, key_point_in_cell, spatial_grid
from .dlo.path import orient_like, path_tangent
from .dlo.raster import rasterize_path
from .dlo.release import oriented_angle, window_line_angle
from .dlo.state import combine_state
from .features import drag_gain_plane, release_offset_planes
from .state import RopeState

if TYPE_CHECKING:
    from manipipe.core.testing.examples import ContractExamples


def metres_to_pixels(camera: CameraModel, *, at: FloatArray, length: float) -> float:
    """How many pixels ``length`` metres on the table plane span around world point ``at``."""
    a = camera.project(np.array([at]))[0]
    b = camera.project(np.array([at + np.array([length, 0.0, 0.0])]))[0]
    return float(np.linalg.norm(b - a))


def image_angle_to_world_yaw(camera: CameraModel, *, pixel: FloatArray, angle: float, plane_z: float) -> float:
    """The world yaw of the image direction ``angle`` (``atan2(dv, du)``) at ``pixel`` on the plane z = plane_z."""
    step = np.array([np.cos(angle), np.sin(angle)])
    ends = camera.pixel_to_plane(np.stack([pixel, pixel + step]), plane_z=plane_z)
    d = ends[1] - ends[0]
    return float(np.arctan2(d[1], d[0]))


class GridPathRepresentation(ShapeRepresentation):
    """State ``s = 2 M_t + M*`` on a ``rows x cols`` grid of the camera image, plus both key-point paths.

    The target goal (key points on the table plane) is projected into the image; its perceived mask
    (a collected target) or, without one, its path drawn with the rope's width is reduced to
    ``M*``; the current mask gives ``M_t``. The target path is
    oriented so that A* is the target end closest to A, the current path's first point. An action
    is a grid cell; its grasp point is the current path's key point inside the cell nearest the
    cell's centre, mapped to the table plane.
    """

    Config = GridPathConfig
    config: GridPathConfig
    _TARGET_CACHE_SIZE: ClassVar[int] = 64

    @classmethod
    def contract_examples(cls, rng: np.random.Generator) -> ContractExamples:
        """The rope examples the contract-test kit feeds this class (see :mod:`.contract_examples`)."""
        from .contract_examples import rope_contract_examples

        return rope_contract_examples(rng)

    def __init__(self, config: GridPathConfig | dict[str, object] | None = None) -> None:
        super().__init__(config)
        self._space = DiscreteSpace.grid(self.config.rows, self.config.cols)
        self._state_space = IntegerBoxSpace((self.config.rows, self.config.cols), 0, 3)
        self._targets: dict[tuple[int, int, int, int | None], tuple[FloatArray, np.ndarray, np.ndarray]] = {}

    @property
    def action_space(self) -> DiscreteSpace:
        """One action per grid cell, row-major."""
        return self._space

    @property
    def state_space(self) -> IntegerBoxSpace:
        """Cells hold 0 (background), 1 (target only), 2 (current only) or 3 (overlap)."""
        return self._state_space

    def target_view(self, goal: ShapeGoal, *, camera: CameraModel, table_height: float) -> tuple[
        FloatArray, np.ndarray, np.ndarray
    ]:
        """The target's pixel path, mask and grid ``M*`` in ``camera`` (cached per goal and camera).

        A goal with a perceived ``mask`` (a collected target) gives that mask; otherwise the key-point
        path is drawn with ``target_width_m``.
        """
        points = np.ascontiguousarray(goal.points, dtype=float)
        perceived = goal.mask
        if perceived is not None and perceived.shape != (camera.height, camera.width):
            raise InvalidInputError(f"{self.registry_name}: target '{goal.name}' has a {perceived.shape[1]}x"
                                    f"{perceived.shape[0]} mask but the camera is {camera.width}x{camera.height}")
        key = (hash(points.tobytes()), hash(camera), hash(float(table_height)),
               None if perceived is None else hash(np.packbits(perceived).tobytes()))
        if key not in self._targets:
            world = np.column_stack([points, np.full(len(points), table_height)])
            path_px = camera.project(world)
            if perceived is not None:
                mask = np.asarray(perceived, dtype=bool)
            else:
                width_px = max(1.0, metres_to_pixels(camera, at=world[len(world) // 2],
                                                     length=self.config.target_width_m))
                mask = rasterize_path(path_px, width=camera.width, height=camera.height, thickness_px=width_px)
            grid = spatial_grid(mask, rows=self.config.rows, cols=self.config.cols,
                                threshold=self.config.grid_threshold)
            if len(self._targets) >= self._TARGET_CACHE_SIZE:
                self._targets.pop(next(iter(self._targets)))
            self._targets[key] = (path_px, mask, grid)
        return self._targets[key]

    def _represent(self, percept: Percept, *, goal: Goal, observation: Observation) -> State:
        if not isinstance(goal, ShapeGoal):
            raise InvalidInputError(f"{self.registry_name}: the goal must be a ShapeGoal (a target path), "
                                    f"got {type(goal).__name__}")
        frame = observation.image()
        camera = frame.camera
        height, width = frame.rgb.shape[:2]
        if (camera.width, camera.height) != (width, height):
            raise InvalidInputError(f"{self.registry_name}: camera is {camera.width}x{camera.height} but the image "
                                    f"is {width}x{height}")
        target_px, target_mask, target_grid = self.target_view(goal, camera=camera,
                                                               table_height=observation.table_height)
        rows, cols = self.config.rows, self.config.cols
        target_world = np.asarray(goal.points, dtype=float)
        current_path: FloatArray | None = None
        current_mask: np.ndarray | None = None
        if percept.found and percept.mask is not None:
            if percept.mask.shape != (height, width):
                raise InvalidInputError(f"{self.registry_name}: percept mask is {percept.mask.shape[::-1]} but the "
                                        f"image is {width}x{height}")
            current_mask = percept.mask.astype(bool)
            current_grid = spatial_grid(current_mask, rows=rows, cols=cols, threshold=self.config.grid_threshold)
            current_path = None if percept.path is None else np.asarray(percept.path, dtype=float)
        else:
            current_grid = np.zeros((rows, cols), dtype=np.uint8)
        if current_path is not None and len(current_path) >= 2:
            oriented = orient_like(target_px, current_path)
            if not np.array_equal(oriented, target_px):
                target_px = oriented
                target_world = target_world[::-1].copy()
        values = combine_state(current_grid, target_grid)
        truth = observation.ground_truth
        true_values = None
        if truth is not None and truth.cable_mask is not None and goal.true_mask is not None \
                and goal.true_mask.shape == truth.cable_mask.shape:
            true_values = combine_state(
                spatial_grid(np.asarray(truth.cable_mask, dtype=bool), rows=rows, cols=cols,
                             threshold=self.config.grid_threshold),
                spatial_grid(goal.true_mask, rows=rows, cols=cols, threshold=self.config.grid_threshold))
        features: dict[str, FloatArray] = {}
        if "release_offset" in self.config.features:
            features |= release_offset_planes(current_grid, current_path, target_px, height=height, width=width)
        if "drag_outcome" in self.config.features:
            features |= drag_gain_plane(current_grid, target_grid, current_path, current_mask, target_px,
                                        height=height, width=width, grid_threshold=self.config.grid_threshold,
                                        bends=self.config.drag_bends)
        return RopeState(
            values=values,
            valid_actions=current_grid.reshape(-1).astype(bool),
            features=features,
            current_grid=current_grid,
            target_grid=target_grid,
            current_path=current_path,
            target_path=target_px,
            current_mask=current_mask,
            target_mask=target_mask,
            camera=camera,
            table_height=observation.table_height,
            goal=goal,
            ground_truth=observation.ground_truth,
            target_world=target_world,
            true_values=true_values,
        )

    def _grasp_target(self, state: State, action: int) -> GraspTarget:
        if not isinstance(state, RopeState):
            raise InvalidInputError(
                f"{self.registry_name}: grasp_target() needs a RopeState, got {type(state).__name__}"
            )
        i, j = self._space.unravel(action)
        camera = state.camera
        if camera is None:
            raise InvalidInputError(f"{self.registry_name}: the state has no camera to map pixels to the table")
        height, width = camera.height, camera.width
        rows, cols = self.config.rows, self.config.cols
        bounds = cell_bounds(i, j, height=height, width=width, rows=rows, cols=cols)
        centre = np.asarray(cell_center(i, j, height=height, width=width, rows=rows, cols=cols), dtype=float)
        path = state.current_path
        void = bool(state.current_grid[i, j] == 0) or path is None or len(path) < 2
        if void:
            pixel = centre
            index: int | None = None
            angle = 0.0
        else:
            assert path is not None
            index = key_point_in_cell(path, i, j, height=height, width=width, rows=rows, cols=cols)
            pixel = path[index].copy()
            tangent = path_tangent(path, index)
            line = window_line_angle(state.current_mask, bounds) if state.current_mask is not None else None
            angle = oriented_angle(line, tangent) if line is not None else float(np.arctan2(tangent[1], tangent[0]))
        world = camera.pixel_to_plane(pixel[None, :], plane_z=state.table_height)[0]
        yaw = image_angle_to_world_yaw(camera, pixel=pixel, angle=angle, plane_z=state.table_height)
        return GraspTarget(action=action, cell=(i, j), pixel=pixel, world=world, angle=yaw, path_index=index,
                           void=void)
