"""Parameters of the ``threshold`` perception plugin (pydantic only: no OpenCV import)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from manipipe.core.config import ComponentConfig

__all__ = ["HsvTriple", "ThresholdConfig"]

_HUE_MAX = 179
_CHANNEL_MAX = 255

HsvTriple = tuple[
    Annotated[int, Field(ge=0, le=_HUE_MAX)],
    Annotated[int, Field(ge=0, le=_CHANNEL_MAX)],
    Annotated[int, Field(ge=0, le=_CHANNEL_MAX)],
]
"""An OpenCV 8-bit HSV colour: H in 0..179, S and V in 0..255."""


class ThresholdConfig(ComponentConfig):
    """How :class:`~manipipe.plugins.perception.threshold.segmenter.ThresholdPerception` segments a rope.

    Hue wrap-around: for ``method="color"``, S and V need ``lower <= upper``, but the hue may wrap:
    when ``hsv_lower[0] > hsv_upper[0]`` the accepted hues are ``H >= hsv_lower[0]`` or
    ``H <= hsv_upper[0]`` (e.g. red: lower H 170, upper H 10).
    """

    method: Literal["otsu", "color", "fixed"] = Field(
        default="otsu",
        description="otsu: Otsu threshold on the blurred grayscale image; color: HSV range "
        "(hsv_lower..hsv_upper); fixed: grayscale threshold at fixed_level.",
    )
    polarity: Literal["dark", "light"] = Field(
        default="dark",
        description="For otsu/fixed: whether the rope is darker or lighter than the table.",
    )
    fixed_level: int = Field(
        default=100,
        ge=0,
        le=_CHANNEL_MAX,
        description="For fixed: rope pixels are gray <= level (dark) or gray > level (light).",
    )
    hsv_lower: HsvTriple = Field(
        default=(0, 0, 0),
        description="For color: lower OpenCV HSV bound (H 0..179, S/V 0..255), inclusive.",
    )
    hsv_upper: HsvTriple = Field(
        default=(_HUE_MAX, _CHANNEL_MAX, 80),
        description="For color: upper OpenCV HSV bound (H 0..179, S/V 0..255), inclusive; "
        "a hue below hsv_lower's wraps around through 0.",
    )
    blur_kernel: int = Field(
        default=3,
        ge=1,
        description="Odd side of the Gaussian blur kernel applied before thresholding (1: no blur).",
    )
    open_kernel: int = Field(
        default=3,
        ge=0,
        description="Side of the elliptical morphological opening kernel (removes specks; 0 disables).",
    )
    close_kernel: int = Field(
        default=5,
        ge=0,
        description="Side of the elliptical morphological closing kernel (fills gaps; 0 disables).",
    )
    min_area_px: int = Field(
        default=30,
        ge=1,
        description="Connected components smaller than this many pixels are dropped.",
    )
    keep: Literal["largest", "all"] = Field(
        default="largest",
        description="Keep only the largest connected component, or all that pass min_area_px.",
    )
    max_area_fraction: float = Field(
        default=0.5,
        gt=0.0,
        le=1.0,
        description="A foreground covering more than this fraction of the image is no rope "
        "(a uniform image, or the wrong polarity).",
    )
    min_contrast: float = Field(
        default=20.0,
        ge=0.0,
        le=255.0,
        description="For otsu/fixed: the mean gray levels of rope and table must differ by at least "
        "this much, else the image has no contrast and no rope is found.",
    )
    n_keypoints: int = Field(
        default=64,
        ge=2,
        description="Number of key points of the path, resampled at uniform arc length.",
    )
    min_skeleton_px: int = Field(
        default=5,
        ge=2,
        description="A longest skeleton path with fewer pixels than this is no rope.",
    )
    smooth_px: int = Field(
        default=2,
        ge=0,
        description="Half-width (in skeleton pixels) of the moving average that smooths the pixel "
        "staircase of the skeleton path before resampling; end points stay fixed; 0 disables.",
    )

    @field_validator("blur_kernel")
    @classmethod
    def _odd_kernel(cls, value: int) -> int:
        if value % 2 != 1:
            raise ValueError(f"blur_kernel must be odd, got {value}")
        return value

    @model_validator(mode="after")
    def _ordered_hsv(self) -> ThresholdConfig:
        for channel, index in (("S", 1), ("V", 2)):
            if self.hsv_lower[index] > self.hsv_upper[index]:
                raise ValueError(
                    f"hsv_lower {channel} ({self.hsv_lower[index]}) must be <= hsv_upper {channel} "
                    f"({self.hsv_upper[index]}); only the hue may wrap around"
                )
        return self
