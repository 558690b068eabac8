"""The ``rope_reshape`` task: target shapes, the Eq. 3 reward and termination (Sec. V-D, V-F, VI)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..camera import CameraModel
from ..dlo.path import path_length, resample_path, scale_to_length
from ..dlo.state import overlap_score, reshaping_reward
from ..dlo.targets import load_target_file, target_library
from ..errors import InvalidInputError
from ..interfaces.task import Task
from ..types import CameraImage, Goal, GoalContext, Observation, ShapeGoal, State
from .config import RopeReshapeConfig

IMAGE_LENGTH_TOLERANCE = 0.25
"""A perceived target may be this much (relative) shorter or longer than the rope before it is refused."""


def camera_workspace(camera: CameraModel, *, plane_z: float) -> tuple[float, float, float, float]:
    """The axis-aligned table rectangle ``(x_min, x_max, y_min, y_max)`` inside the camera's view.

    The image corners are cast onto the plane ``z = plane_z``; the rectangle is the largest
    axis-aligned one inside their quadrilateral for a camera whose image axes follow world x and y
    (an overhead camera, possibly tilted), which is what the rope scenes use.
    """
    w, h = camera.width, camera.height
    corners = camera.pixel_to_plane(np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]]), plane_z=plane_z)
    xs, ys = np.sort(corners[:, 0]), np.sort(corners[:, 1])
    return float(xs[1]), float(xs[2]), float(ys[1]), float(ys[2])


def goal_from_image(
    path: str | Path,
    *,
    perception: object,
    camera: CameraModel,
    table_height: float,
    rope_length: float,
    n_points: int,
    rng: np.random.Generator,
    keep_mask: bool = False,
) -> ShapeGoal:
    """A target from an image of the rope in the target shape, seen by ``camera``, through ``perception``.

    The perceived key points are cast onto the table plane, resampled to ``n_points`` and scaled
    about their first point to the rope's length (a skeleton is a little shorter than the rope).
    With ``keep_mask`` the perceived mask becomes the goal's mask (the target grid ``M*``).

    Raises:
        InvalidInputError: unreadable image, wrong size, no rope found, or a length far from the rope's.
    """
    import cv2

    from ..interfaces.perception import Perception

    if not isinstance(perception, Perception):
        raise InvalidInputError(f"{path}: a target image needs a perception component (spec section 'perception')")
    file = Path(path)
    if not file.is_file():
        raise InvalidInputError(f"{file}: no such target image")
    bgr = cv2.imread(str(file), cv2.IMREAD_COLOR)
    if bgr is None:
        raise InvalidInputError(
            f"{file}: cannot read the target image (valid: PNG, JPEG or another format OpenCV reads)"
        )
    rgb = np.ascontiguousarray(bgr[:, :, ::-1]).astype(np.uint8, copy=False)
    if rgb.shape[:2] != (camera.height, camera.width):
        raise InvalidInputError(
            f"{file}: target image is {rgb.shape[1]}x{rgb.shape[0]} but the camera is {camera.width}x{camera.height}"
        )
    percept = perception.perceive(
        Observation(images={"target": CameraImage(rgb=rgb, camera=camera)}, table_height=table_height), rng=rng
    )
    if not percept.found or percept.path is None:
        raise InvalidInputError(f"{file}: {percept.reason or 'no rope found in the target image'}")
    world = camera.pixel_to_plane(percept.path, plane_z=table_height)[:, :2]
    length = path_length(world)
    if abs(length - rope_length) > IMAGE_LENGTH_TOLERANCE * rope_length:
        raise InvalidInputError(
            f"{file}: the rope in the target image is {length:.3f} m long, the rope is {rope_length:.3f} m "
            f"(allowed: within {IMAGE_LENGTH_TOLERANCE:.0%})"
        )
    points = scale_to_length(resample_path(world, n_points), rope_length)
    mask = np.asarray(percept.mask, dtype=bool) if keep_mask and percept.mask is not None else None
    return ShapeGoal(name=file.stem, points=points, family="image", mask=mask)


class RopeReshapeTask(Task):
    """Bring the rope to a target shape; reward Eq. 3, success when rho exceeds the threshold.

    Goals are the built-in library (``library_size`` shapes of the rope's own length, placed inside
    the camera's view of the table) plus any target files and target images.
    """

    Config = RopeReshapeConfig
    config: RopeReshapeConfig

    def _goals(self, *, context: GoalContext, rng: np.random.Generator) -> list[Goal]:
        cfg = self.config
        if context.rope_length is None:
            raise InvalidInputError(f"{self.registry_name}: the scene did not say how long the rope is")
        workspace = context.workspace
        if workspace is None:
            if context.camera is None:
                raise InvalidInputError(f"{self.registry_name}: need a workspace or a camera to place targets")
            workspace = camera_workspace(context.camera, plane_z=context.table_height)
        goals: list[Goal] = []
        if cfg.library_size:
            for shape in target_library(rope_length=context.rope_length, workspace=workspace,
                                        n_points=cfg.n_keypoints, rng=rng, count=cfg.library_size,
                                        margin=cfg.workspace_margin):
                goals.append(ShapeGoal(name=shape.name, points=shape.points, family=shape.family))
        for file in cfg.target_files:
            shape = load_target_file(file, rope_length=context.rope_length, n_points=cfg.n_keypoints)
            goals.append(ShapeGoal(name=shape.name, points=shape.points, family=shape.family))
        for image in cfg.target_images:
            if context.camera is None:
                raise InvalidInputError(f"{image}: a target image needs the scene's camera")
            goals.append(goal_from_image(image, perception=context.perception, camera=context.camera,
                                         table_height=context.table_height, rope_length=context.rope_length,
                                         n_points=cfg.n_keypoints, rng=rng,
                                         keep_mask=cfg.target_grid == "perceived"))
        return goals

    def _reward(self, *, state: State, action: int, next_state: State) -> float:
        cols = state.values.shape[1]
        cell = (action // cols, action % cols)
        return reshaping_reward(state.values, cell, next_state.values, k=self.config.reward_gain)

    def is_success(self, state: State) -> bool:
        """Whether the overlap score exceeds the success threshold."""
        return overlap_score(state.values) > self.config.success_threshold

    def is_truncated(self, *, step: int) -> bool:
        """Whether ``max_steps`` steps have been taken."""
        return step >= self.config.max_steps
