"""Rope segmentation by thresholding, and its ordered key-point path from the mask's skeleton.

The pipeline (section V-B of the DLO-reshaping paper: a binary mask and a sorted walk of key points
from one end point to the other):

1. threshold the RGB image: Otsu or a fixed level on the blurred grayscale image, or an HSV range;
2. morphological opening (removes specks) then closing (fills small gaps);
3. connected components: drop those under ``min_area_px``, keep the largest or all;
4. skeletonize the mask, build the 8-connected graph of skeleton pixels (edge weights 1 and
   sqrt(2)) and take its longest trail from a free end (see
   :func:`~manipipe.plugins.perception.threshold.skeleton.longest_skeleton_path`): the
   tree diameter when the skeleton has no loop, so short spurs are ignored, and a walk round the
   loop when the rope crosses itself;
5. smooth the pixel staircase, move each free end of the walk to the centre of the rope's end cap
   (a skeleton stops short of, or runs into, the tip) and resample the path to ``n_keypoints``
   points at uniform arc length.

Pixel coordinates follow :mod:`manipipe.core.camera`: ``(u, v)`` floats where the pixel in column
``c`` and row ``r`` has its centre at ``(c + 0.5, r + 0.5)``. The path starts at the end point whose
pixel comes first in raster order (smaller row, then smaller column), so its orientation is
deterministic.
"""

from __future__ import annotations

import math
from typing import ClassVar

import cv2
import numpy as np
from numpy.typing import NDArray
from skimage.morphology import skeletonize

from manipipe.core.interfaces.perception import Perception
from manipipe.core.types import BoolArray, FloatArray, Observation, Percept

from .config import ThresholdConfig
from .skeleton import longest_skeleton_path

__all__ = ["ThresholdPerception", "percept_from_mask", "resample_uniform"]


class _NoRopeError(Exception):
    """Internal signal: no rope in the image, with the reason as message."""


class ThresholdPerception(Perception):
    """Thresholding + morphology + skeleton: a rope mask and its ordered key-point path.

    Deterministic: the same image always gives the same percept (``rng`` is accepted and unused).
    """

    Config: ClassVar[type[ThresholdConfig]] = ThresholdConfig
    provides: ClassVar[frozenset[str]] = frozenset({"mask", "path"})
    config: ThresholdConfig

    def _perceive(self, observation: Observation, *, rng: np.random.Generator) -> Percept:
        rgb = np.ascontiguousarray(observation.image().rgb)
        height, width = rgb.shape[:2]
        try:
            mask, features = self._segment(rgb)
        except _NoRopeError as why:
            return Percept(found=False, reason=f"no rope found: {why}", image_size=(int(width), int(height)))
        cfg = self.config
        return percept_from_mask(mask, features=features, n_keypoints=cfg.n_keypoints,
                                 min_skeleton_px=cfg.min_skeleton_px, smooth_px=cfg.smooth_px)

    def _segment(self, rgb: NDArray[np.uint8]) -> tuple[BoolArray, dict[str, float | int | str]]:
        """The cleaned rope mask and a few numbers about it; raises :class:`_NoRopeError`."""
        cfg = self.config
        raw = self._threshold(rgb)
        count = int(np.count_nonzero(raw))
        if count == 0:
            raise _NoRopeError("no pixel passes the threshold")
        fraction = count / raw.size
        if fraction > cfg.max_area_fraction:
            raise _NoRopeError(
                f"the foreground covers {fraction:.0%} of the image (> max_area_fraction="
                f"{cfg.max_area_fraction}): a uniform image or the wrong polarity"
            )
        fg = raw.astype(np.uint8)
        if cfg.open_kernel > 1:
            fg = np.asarray(cv2.morphologyEx(fg, cv2.MORPH_OPEN, _ellipse(cfg.open_kernel)), dtype=np.uint8)
        if cfg.close_kernel > 1:
            fg = np.asarray(cv2.morphologyEx(fg, cv2.MORPH_CLOSE, _ellipse(cfg.close_kernel)), dtype=np.uint8)
        if not fg.any():
            raise _NoRopeError(f"the opening (open_kernel={cfg.open_kernel}) removed every foreground pixel")
        n_labels, labels, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8)
        areas = stats[1:n_labels, cv2.CC_STAT_AREA]
        big = np.flatnonzero(areas >= cfg.min_area_px)
        if big.size == 0:
            raise _NoRopeError(
                f"no connected component of at least min_area_px={cfg.min_area_px} px "
                f"(the largest has {int(areas.max())} px)"
            )
        kept = big[[int(np.argmax(areas[big]))]] if cfg.keep == "largest" else big
        mask: BoolArray = np.isin(labels, kept + 1)
        features: dict[str, float | int | str] = {
            "area_px": int(np.count_nonzero(mask)),
            "components": int(kept.size),
        }
        return mask, features

    def _threshold(self, rgb: NDArray[np.uint8]) -> NDArray[np.bool_]:
        """The raw foreground (before morphology); raises :class:`_NoRopeError` on a contrast-less image."""
        cfg = self.config
        k = cfg.blur_kernel
        if cfg.method == "color":
            smooth = cv2.GaussianBlur(rgb, (k, k), 0) if k > 1 else rgb
            hsv = cv2.cvtColor(smooth, cv2.COLOR_RGB2HSV)
            (h0, s0, v0), (h1, s1, v1) = cfg.hsv_lower, cfg.hsv_upper
            if h0 <= h1:
                inside = cv2.inRange(hsv, np.array([h0, s0, v0]), np.array([h1, s1, v1]))
            else:  # hue wraps around through 0 (e.g. red)
                high = cv2.inRange(hsv, np.array([h0, s0, v0]), np.array([179, s1, v1]))
                low = cv2.inRange(hsv, np.array([0, s0, v0]), np.array([h1, s1, v1]))
                inside = cv2.bitwise_or(high, low)
            return np.asarray(inside > 0)
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        if k > 1:
            gray = cv2.GaussianBlur(gray, (k, k), 0)
        spread = int(gray.max()) - int(gray.min())
        if spread < cfg.min_contrast or spread == 0:
            raise _NoRopeError(
                f"the image has no contrast (gray range {spread}, min_contrast={cfg.min_contrast})"
            )
        if cfg.method == "otsu":
            level, _ = cv2.threshold(gray, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        else:
            level = float(cfg.fixed_level)
        rope = gray <= level if cfg.polarity == "dark" else gray > level
        if rope.any() and not rope.all():
            difference = abs(float(gray[rope].mean()) - float(gray[~rope].mean()))
            if difference < cfg.min_contrast:
                raise _NoRopeError(
                    f"no contrast between rope and table (mean gray difference {difference:.1f} < "
                    f"min_contrast={cfg.min_contrast})"
                )
        return np.asarray(rope)


def percept_from_mask(mask: BoolArray, *, features: dict[str, float | int | str] | None = None, n_keypoints: int = 64,
                      min_skeleton_px: int = 5, smooth_px: int = 2) -> Percept:
    """The percept of a rope ``mask``: the mask and its ordered key-point path (steps 4 and 5 above).

    Any segmenter's mask (a threshold's, a network's) becomes a percept this way; a skeleton
    shorter than ``min_skeleton_px`` is no rope (``found=False`` with the reason).
    """
    height, width = mask.shape
    size = (int(width), int(height))
    features = dict(features or {})
    skeleton = np.asarray(skeletonize(mask), dtype=np.bool_)  # type: ignore[no-untyped-call]
    distance = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)
    width_px = 2.0 * float(np.median(distance[skeleton])) if skeleton.any() else 0.0
    walk = longest_skeleton_path(skeleton, max_reuse_px=3.0 * width_px)
    if len(walk.pixels) < min_skeleton_px:
        return Percept(found=False, reason=f"no rope found: skeleton too short ({len(walk.pixels)} px < "
                       f"min_skeleton_px={min_skeleton_px})", image_size=size)
    if tuple(walk.pixels[0]) > tuple(walk.pixels[-1]):
        walk = walk.reversed()
    pixels = walk.pixels
    points = pixels[:, ::-1].astype(np.float64) + 0.5
    points = _smooth(points, smooth_px)
    half_width = max(float(np.median(distance[pixels[:, 0], pixels[:, 1]])) - 0.5, 0.5)
    if walk.free_ends[1]:
        points = _fit_end(points, mask, half_width)
    if walk.free_ends[0]:
        points = _fit_end(points[::-1], mask, half_width)[::-1]
    path, length = resample_uniform(points, n_keypoints)
    features.update(skeleton_px=len(pixels), length_px=length, half_width_px=half_width, free_ends=sum(walk.free_ends))
    return Percept(found=True, mask=mask, path=path, image_size=size, features=features)


def _ellipse(size: int) -> NDArray[np.uint8]:
    return np.asarray(cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)), dtype=np.uint8)


def _smooth(points: FloatArray, half_width: int) -> FloatArray:
    """Centred moving average whose window shrinks near the ends, so the end points stay fixed."""
    n = len(points)
    if half_width <= 0 or n < 3:
        return points
    i = np.arange(n)
    k = np.minimum(np.minimum(i, n - 1 - i), half_width)
    sums = np.vstack([np.zeros((1, 2)), np.cumsum(points, axis=0)])
    out: FloatArray = (sums[i + k + 1] - sums[i - k]) / (2 * k + 1)[:, None]
    return out


def _fit_end(points: FloatArray, mask: BoolArray, half_width: float) -> FloatArray:
    """Move the last point to the centre of the rope's end cap.

    A skeleton stops short of (or runs into) the rope's tip depending on the end's shape. March
    from the last point along the path's end direction to the mask's edge, then step back by the
    rope's half-width (not where the rope leaves the image: its end there is the image's edge):
    extend the path when that lies beyond its end (by at most about twice the half-width), trim it
    when before (by at most half the path's length).
    """
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    length = float(arc[-1])
    if length <= 0.0:
        return points
    end = points[-1]
    back_at = length - min(2.0 * half_width + 2.0, length)
    back = np.array([np.interp(back_at, arc, points[:, i]) for i in (0, 1)])
    direction = end - back
    norm = float(np.linalg.norm(direction))
    if norm == 0.0:
        return points
    direction = direction / norm
    height, width = mask.shape
    step, reach, cut_off = 0.25, 0.0, False
    while reach < 3.0 * half_width + 2.0:  # a skeleton end is never far from the tip
        u, v = end + (reach + step) * direction
        col, row = math.floor(u), math.floor(v)
        if not (0 <= col < width and 0 <= row < height):
            cut_off = True
            break
        if not mask[row, col]:
            break
        reach += step
    shift = reach if cut_off else reach - half_width  # a rope cut off by the image ends at its edge
    if shift > step:
        return np.vstack([points, end + shift * direction])
    trim = min(-shift, 0.5 * length)
    if trim <= step:
        return points
    cut = length - trim
    keep = arc < cut
    tip = np.array([np.interp(cut, arc, points[:, i]) for i in (0, 1)])
    return np.vstack([points[keep], tip])


def resample_uniform(points: FloatArray, n: int) -> tuple[FloatArray, float]:
    """Resample a polyline to ``n`` points at uniform arc length, end points included.

    Args:
        points: ``(K, 2)`` polyline, ``K >= 1``.
        n: number of output points, ``n >= 2``.

    Returns:
        The ``(n, 2)`` float64 points and the polyline's length.
    """
    points = np.asarray(points, dtype=np.float64)
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    keep = np.concatenate([[True], steps > 0.0])
    points, steps = points[keep], steps[steps > 0.0]
    if len(points) == 1:
        return np.repeat(points, n, axis=0), 0.0
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    length = float(arc[-1])
    targets = np.linspace(0.0, length, n)
    out = np.column_stack([np.interp(targets, arc, points[:, 0]), np.interp(targets, arc, points[:, 1])])
    out[0], out[-1] = points[0], points[-1]
    return out, length
