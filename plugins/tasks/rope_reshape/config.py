"""Params of the rope-reshaping application's components (pydantic only, imported at registration)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, ValidationInfo, field_validator

from manipipe.core.config import ComponentConfig, spec_relative

from .scene_config import RopeOnTableConfig

__all__ = [
    "GridPathConfig",
    "ImageSize",
    "OracleConfig",
    "PathOrderConfig",
    "ProjectionReleaseConfig",
    "RandomFreePointConfig",
    "RopeReshapeConfig",
]

ImageSize = tuple[Annotated[int, Field(ge=1)], Annotated[int, Field(ge=1)]]
"""An image size ``(width, height)`` in pixels."""


class GridPathConfig(ComponentConfig):
    """Params of the ``grid_path`` representation (spatial grid matrix + key-point path, Sec. V-B)."""

    rows: int = Field(10, ge=1, le=200, description="Grid rows (n_rows).")
    cols: int = Field(16, ge=1, le=200, description="Grid columns (n_cols).")
    grid_threshold: float = Field(
        0.1, gt=0.0, le=1.0, description="g_Th: a cell is 1 when the mean of the mask in its window is >= this."
    )
    target_width_m: float = Field(
        0.012, gt=0.0, le=0.2,
        description="Width (m) a target path is drawn with to make its mask (the rope's diameter).",
    )


class ProjectionReleaseConfig(ComponentConfig):
    """Params of the ``projection`` release rule (s = floor(k m / n + 1/2), Sec. V-C)."""

    angle: Literal["line_fit", "path_tangent"] = Field(
        "line_fit", description="Gripper angles from a line fit in the cell window, or from the path tangent only."
    )


class RopeReshapeConfig(ComponentConfig):
    """Params of the ``rope_reshape`` task: its scene, target shapes, Eq. 3 reward and termination."""

    scene: RopeOnTableConfig = Field(
        default_factory=RopeOnTableConfig,
        description="The rope-on-table scene (table, rope, camera, lighting, appearance, robot, settling, health) "
        "every simulator compiles.")

    library_size: int = Field(30, ge=0, le=1000, description="Target shapes drawn from the built-in library.")
    target_files: list[str] = Field(
        default_factory=list, description="Extra targets: JSON or NPY key points in table-plane metres (a relative "
        "path starts from the spec file's folder; checked when the spec is validated)."
    )
    target_images: list[str] = Field(
        default_factory=list, description="Extra targets: images of the rope in the target shape (perceived; a "
        "relative path starts from the spec file's folder; readable and of the camera's size when validated)."
    )
    n_keypoints: int = Field(64, ge=2, le=2000, description="Key points per target path.")

    @field_validator("target_files")
    @classmethod
    def _target_files_load(cls, files: list[str], info: ValidationInfo) -> list[str]:
        from manipipe.core.errors import InvalidInputError

        from .dlo.targets import load_target_file

        if not isinstance(info.context, dict):  # built in code, not from a spec: checked when the goals are made
            return files
        scene = info.data.get("scene")
        resolved = []
        for file in files:
            path = spec_relative(file, info)
            if scene is not None:
                try:
                    load_target_file(path, cable_length=scene.rope.length)
                except InvalidInputError as error:
                    raise ValueError(str(error)) from None
            resolved.append(str(path))
        return resolved

    @field_validator("target_images")
    @classmethod
    def _target_images_read(cls, images: list[str], info: ValidationInfo) -> list[str]:
        if not isinstance(info.context, dict):
            return images
        scene = info.data.get("scene")
        resolved = []
        for image in images:
            path = spec_relative(image, info)
            if not path.is_file():
                raise ValueError(f"{path}: no such target image (a regular file: PNG, JPEG or another format OpenCV "
                                 "reads)")
            if scene is not None:
                import cv2

                bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
                if bgr is None:
                    raise ValueError(f"{path}: cannot read the target image (valid: PNG, JPEG or another format "
                                     "OpenCV reads)")
                width, height = scene.camera.width, scene.camera.height
                if bgr.shape[:2] != (height, width):
                    raise ValueError(f"{path}: target image is {bgr.shape[1]}x{bgr.shape[0]} but the camera is "
                                     f"{width}x{height}")
            resolved.append(str(path))
        return resolved
    reward_gain: float = Field(10.0, gt=0.0, description="k in Eq. 3.")
    success_threshold: float = Field(0.9, gt=0.0, le=1.0, description="Success when rho exceeds this.")
    success_on: Literal["perceived", "ground_truth"] = Field(
        "perceived",
        description="Which rho success, termination and the final score are judged on: 'perceived' (the paper's: "
        "the grids of what perception sees) or 'ground_truth' (the grids of the simulator's rope mask and of its "
        "mask in each collected target: a perception that fails or sees a wrong rope cannot count as success; for "
        "comparing perceptions). The learner's state and reward stay perceived either way.",
    )
    max_steps: int = Field(18, ge=1, description="Steps before an episode is truncated.")
    workspace_margin: float = Field(0.02, ge=0.0, description="Keep targets this far (m) inside the camera's view.")
    settle_targets: bool = Field(
        True,
        description="Collect each target from the simulated rope, as the paper collected its 30 targets from the real "
        "rope: the rope is laid out in the library shape and let settle, its settled vertices become the target path "
        "and, with target_grid 'perceived', the scene camera's image of it, through the pipeline's perception, "
        "becomes the target mask M* (corners an elastic rope cannot hold relax, so every target is reachable). "
        "Needs a simulator.",
    )
    target_grid: Literal["perceived", "drawn"] = Field(
        "perceived",
        description="How M* is made from a collected (or image) target: 'perceived' uses the perceived mask of the "
        "rope laid out in the target, so a rope in the target shape scores rho = 1; 'drawn' draws the key-point path "
        "with the representation's target width (cells the rope only clips then differ, and a rope laid out in "
        "the target scores rho > 0.9 on only about two thirds of the library).",
    )


class RandomFreePointConfig(ComponentConfig):
    """The ``random_free_point`` baseline has no parameters: it grasps a random cell with s == 2."""


class PathOrderConfig(ComponentConfig):
    """Parameters of the ``path_order`` baseline."""

    image_size: ImageSize | None = Field(
        default=None,
        description="(width, height) of the image the key points are in, used only when the state has "
        "neither a camera nor a mask to take it from.",
    )


class OracleConfig(ComponentConfig):
    """Parameters of the ``oracle`` demonstrator."""

    source: Literal["ground_truth", "perception"] = Field(
        default="ground_truth",
        description="ground_truth: simulator rope vertices vs the target on the table (metres); "
        "perception: the current key-point path vs the target path (pixels). ground_truth falls back "
        "to perception when the state carries no ground truth, target_world or camera.",
    )
    lookahead: bool = Field(
        default=True,
        description="ground_truth: score every graspable cell by the overlap (plus shape and tangle terms) its "
        "pick-and-drop would give under a stiff follow-the-leader drag model of the rope and take the best (falls "
        "back to the farthest-point rule when no cell is predicted to score above the current overlap).",
    )
    model: Literal["simulator", "drag"] = Field(
        default="simulator",
        description="lookahead: how a cell's pick-and-drop is predicted. simulator: executed from the current state "
        "in the pipeline's own simulator (lent as a transition model when its scene saves and restores its state) "
        "and rolled back, so the score is the real outcome; drag: a follow-the-leader drag model of the rope (also "
        "used when no simulator is lent, e.g. outside a pipeline).",
    )
    candidates: int = Field(
        default=0, ge=0,
        description="simulator: simulate only this many graspable cells, the best by the drag model (0: every one).",
    )
    plateau_branches: int = Field(
        default=3, ge=0,
        description="simulator: when no single move raises the overlap, look a second move ahead from this many of "
        "the best first moves and take the first move of the best pair (0: never).",
    )
    grid_threshold: float = Field(
        default=0.1, gt=0.0, le=1.0,
        description="lookahead (drag): g_Th of the predicted grids (use the representation's grid_threshold).",
    )
    bends: tuple[Annotated[float, Field(ge=0.0)], ...] = Field(
        default=(0.0,), min_length=1,
        description="lookahead: widths (in rope points) over which the drag model spreads the follow-the-leader "
        "displacement, for the simulated rope's bending stiffness (0: plain follow-the-leader); a cell's score is "
        "the mean over these models.",
    )
    shape_weight: float = Field(
        default=0.0, ge=0.0,
        description="lookahead: weight of the predicted relative drop of the mean vertex-to-target distance "
        "added to the predicted overlap score.",
    )
    tangle_penalty: float = Field(
        default=0.0, ge=0.0,
        description="lookahead: subtracted from a cell's score when its predicted rope crosses itself more "
        "often than the target.",
    )
    reach_m: float = Field(
        default=0.015, gt=0.0,
        description="lookahead: a cell whose grasp point is farther than this (m) from every rope vertex is "
        "skipped (the gripper's reach: it would close on nothing).",
    )
    tolerance_m: float = Field(
        default=0.005,
        ge=0.0,
        description="ground_truth: a vertex this close (metres, on the table plane) to its projected "
        "target point counts as placed.",
    )
    tolerance_px: float = Field(
        default=2.0,
        ge=0.0,
        description="perception: a key point this close (pixels) to its projected target point counts "
        "as placed.",
    )
    image_size: ImageSize | None = Field(
        default=None,
        description="perception: (width, height) of the key points' image, used only when the state has "
        "neither a camera nor a mask to take it from.",
    )
