"""Params of the reference components that live in core (pydantic only, imported at registration)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ..config import ComponentConfig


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
    """Params of the ``rope_reshape`` task: target shapes, Eq. 3 reward and termination."""

    library_size: int = Field(30, ge=0, le=1000, description="Target shapes drawn from the built-in library.")
    target_files: list[str] = Field(
        default_factory=list, description="Extra targets: JSON or NPY key points in table-plane metres."
    )
    target_images: list[str] = Field(
        default_factory=list, description="Extra targets: images of the rope in the target shape (perceived)."
    )
    n_keypoints: int = Field(64, ge=2, le=2000, description="Key points per target path.")
    reward_gain: float = Field(10.0, gt=0.0, description="k in Eq. 3.")
    success_threshold: float = Field(0.9, gt=0.0, le=1.0, description="Success when rho exceeds this.")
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


class PrimitiveConfig(ComponentConfig):
    """Params of the ``pick`` and ``drop`` primitives (paper Sec. III)."""

    approach_height: float = Field(0.05, gt=0.0, le=0.5, description="z' (m): approach offset above the target.")
    clearance: float = Field(
        0.004, ge=0.0, le=0.05, description="Height (m) above the table the fingers stop at when descending."
    )
