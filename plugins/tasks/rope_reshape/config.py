"""Params of the rope-reshaping application's components (pydantic only, imported at registration)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, Field, ValidationInfo, field_validator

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
    features: tuple[Literal["release_offset", "drag_outcome"], ...] = Field(
        ("release_offset",),
        description="The feature planes every state carries (State.features; a learner's input only when told, "
        "e.g. the dqn's input_features): release_offset (release_drow, release_dcol, release_distance: where the "
        "projection rule releases each rope cell's grasp); drag_outcome (drag_gain: the overlap gain a "
        "follow-the-leader drag model of the perceived path predicts for grasping each rope cell, a model-based "
        "prior beyond the paper's state).",
    )
    drag_bends: tuple[Annotated[float, Field(ge=0.0, le=50.0)], ...] = Field(
        (0.0, 2.0, 4.0), min_length=1,
        description="drag_outcome: the drag model's stiffness widths in key points (0: plain follow-the-leader); "
        "the predicted gain is the mean over them.",
    )

    @field_validator("features")
    @classmethod
    def _features_once(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        if len(set(value)) != len(value):
            raise ValueError(f"features names a feature twice: {list(value)}")
        return value


class ProjectionReleaseConfig(ComponentConfig):
    """Params of the ``projection`` release rule (s = floor(k m / n + 1/2), Sec. V-C)."""

    angle: Literal["line_fit", "path_tangent"] = Field(
        "line_fit", description="Gripper angles from a line fit in the cell window, or from the path tangent only."
    )


def _target_file_loads(file: str, info: ValidationInfo) -> str:
    """A spec's target file, resolved from the spec's folder: it loads, has the rope's length, lies on the table top."""
    from manipipe.core.errors import InvalidInputError

    from .dlo.targets import load_target_file

    if not isinstance(info.context, dict):  # built in code, not from a spec: checked when the goals are made
        return file
    path = spec_relative(file, info)
    scene = info.data.get("scene")
    if scene is not None:
        try:
            shape = load_target_file(path, cable_length=scene.rope.length)
        except InvalidInputError as error:
            raise ValueError(str(error)) from None
        (x, y), table = scene.camera.look_at, scene.table
        lo, hi = (x - table.size_x / 2, y - table.size_y / 2), (x + table.size_x / 2, y + table.size_y / 2)
        points = shape.points
        if (points[:, 0].min() < lo[0] or points[:, 1].min() < lo[1] or points[:, 0].max() > hi[0]
                or points[:, 1].max() > hi[1]):
            raise ValueError(f"{path}: the target path leaves the table top x {lo[0]:.3f}..{hi[0]:.3f}, "
                             f"y {lo[1]:.3f}..{hi[1]:.3f} m (its points span x {points[:, 0].min():.3f}.."
                             f"{points[:, 0].max():.3f}, y {points[:, 1].min():.3f}..{points[:, 1].max():.3f} m): "
                             "give table-plane metres inside it (task.params.scene.table, camera.look_at)")
    elif path.suffix.lower() not in (".json", ".npy") or not path.is_file():  # the scene is invalid: say this too
        raise ValueError(f"{path}: file not found or not a target file; expected an existing .json or .npy file")
    return str(path)


def _target_image_reads(image: str, info: ValidationInfo) -> str:
    """A spec's target image, resolved from the spec's folder: readable, of the camera's size, not blank."""
    from manipipe.core.errors import InvalidInputError

    from .task import read_target_image

    if not isinstance(info.context, dict):
        return image
    path = spec_relative(image, info)
    scene = info.data.get("scene")
    try:
        read_target_image(path, size=None if scene is None else (scene.camera.width, scene.camera.height))
    except InvalidInputError as error:
        raise ValueError(str(error)) from None
    return str(path)


class RopeReshapeConfig(ComponentConfig):
    """Params of the ``rope_reshape`` task: its scene, target shapes, Eq. 3 reward and termination."""

    scene: RopeOnTableConfig = Field(
        default_factory=RopeOnTableConfig,
        description="The rope-on-table scene (table, rope, camera, lighting, appearance, robot, settling, health) "
        "every simulator compiles.")

    library_size: int = Field(30, ge=0, le=1000, description="Target shapes drawn from the built-in library.")
    target_files: list[Annotated[str, AfterValidator(_target_file_loads)]] = Field(
        default_factory=list, description="Extra targets: JSON or NPY key points in table-plane metres (a relative "
        "path starts from the spec file's folder; checked when the spec is validated: readable, the rope's length, "
        "on the table top)."
    )
    target_images: list[Annotated[str, AfterValidator(_target_image_reads)]] = Field(
        default_factory=list, description="Extra targets: images of the rope in the target shape (perceived; a "
        "relative path starts from the spec file's folder; readable, of the camera's size and not blank when "
        "validated)."
    )
    n_keypoints: int = Field(64, ge=2, le=2000, description="Key points per target path.")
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
