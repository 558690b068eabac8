"""Parameters of the heuristic grasp policies (pydantic only)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from manipipe.core.config import ComponentConfig

__all__ = [
    "ImageSize",
    "OracleConfig",
    "PathOrderConfig",
    "RandomConfig",
    "RandomFreePointConfig",
]

ImageSize = tuple[Annotated[int, Field(ge=1)], Annotated[int, Field(ge=1)]]
"""An image size ``(width, height)`` in pixels."""


class RandomConfig(ComponentConfig):
    """The ``random`` baseline has no parameters: it grasps a uniformly random cell."""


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
