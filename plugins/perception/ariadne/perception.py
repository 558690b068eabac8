"""``AriadnePerception``: the rope as the most likely walk on a superpixel graph between its two end points.

Section V-B of the DLO-reshaping paper: Ariadne segments the image into superpixels, builds their
adjacency graph and walks it from one end point of the rope to the other; the walk gives both the
mask (its superpixels) and the ordered key points (their centroids, smoothed by a B-spline). The
walk itself is in :mod:`manipipe.plugins.perception.ariadne.walk`; this module picks the mask that
bounds the superpixels and the end points that seed the walk, and turns the walk into a percept.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import cv2
import numpy as np
from numpy.typing import NDArray
from skimage.morphology import skeletonize

from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces.perception import Perception
from manipipe.core.types import ActionOutcome, BoolArray, FloatArray, Observation, Percept
from manipipe.plugins.perception.threshold.segmenter import ThresholdPerception, resample_uniform

from .config import AriadneConfig
from .walk import (
    Superpixels,
    WalkParams,
    WalkResult,
    match_cables,
    partner_ends,
    spline_path,
    superpixels,
    walk_between,
    walk_length_px,
)

__all__ = ["AriadnePerception", "AriadneTrace"]

_DEFAULT_SIZE_PX = 16.0
"""Superpixel side without a mask to measure the rope's width on."""


@dataclass(frozen=True)
class AriadneTrace:
    """A percept and how Ariadne made it: the superpixel graph (None when it stopped before) and the walk."""

    percept: Percept
    graph: Superpixels | None
    nodes: list[int]
    scale: float = 1.0
    """The graph's pixels per image pixel (the walk runs on a smaller copy of a large image: ``working_width_px``)."""


class _NoRopeError(Exception):
    """Internal signal: no rope, the reason as message."""


class AriadnePerception(Perception):
    """Superpixels (inside a rope mask, or over the whole image), the walk between the end points, its B-spline.

    The percept's mask is the walked superpixels (inside the mask when there is one), its path the
    walk's centroids from end point to end point, smoothed and resampled to ``n_keypoints`` points;
    it starts at the end point whose pixel comes first in raster order, as ``threshold``'s does.
    Random walks draw from the ``rng`` passed in: the same image and seed give the same percept.
    """

    Config: ClassVar[type[AriadneConfig]] = AriadneConfig
    provides: ClassVar[frozenset[str]] = frozenset({"mask", "path"})
    config: AriadneConfig

    def __init__(self, config: AriadneConfig | Mapping[str, Any] | None = None) -> None:
        super().__init__(config)
        self._segmenter: Any = None
        self._detector: Any = None
        self._last: tuple[Superpixels, list[int], float] | None = None
        self._void_px: list[tuple[int, FloatArray]] = []
        """Where the gripper closed on nothing in this episode, each with its grasp's number (``feedback: grasps``)."""
        self._held_px: tuple[int, FloatArray] | None = None
        """The release pixel of the episode's last grasp that held (the rope lies there), with its number."""
        self._grasps = 0
        """Grasps heard of in this episode."""
        self._latest: NDArray[np.uint8] | None = None
        """The last image perceived, as the copy images are compared on (``motion: difference``)."""
        self._before: NDArray[np.uint8] | None = None
        """The image perceived before the episode's last grasp that held (``motion: difference``)."""
        if self.config.mask == "learned":
            from manipipe.plugins.perception.learned.segmentation import DloSegmentationPerception

            self._segmenter = DloSegmentationPerception(self.config.segmentation.model_copy(update={"keep": "all"}))
        if self.config.endpoints == "detector":
            from manipipe.plugins.perception.learned.endpoints import DloEndpointsPerception

            # the detector keeps as many candidates as the walk is to pair (its own top_k if that is more)
            detector = self.config.detector
            self._detector = DloEndpointsPerception(detector.model_copy(
                update={"top_k": max(detector.top_k, self.config.candidates)}))

    def begin_episode(self) -> None:
        """Forget the grasps and images of the last episode: the rope lies elsewhere now."""
        self._void_px, self._held_px, self._grasps = [], None, 0
        self._latest = self._before = None

    def observe_outcome(self, outcome: ActionOutcome) -> None:
        """Remember where a grasp caught nothing (not the rope) and where the last one that held let go (the rope).

        With ``motion: difference``, a grasp that held also keeps the image perceived before it: what changes
        from it is where the grasp moved the rope.
        """
        if self.config.motion == "difference" and outcome.completed and not outcome.void_grasp:
            self._before = self._latest
        if self.config.feedback == "none":
            return
        if outcome.void_grasp and outcome.grasp.pixel is not None:
            self._void_px.append((self._grasps, np.array(outcome.grasp.pixel, dtype=np.float64)[:2]))
        elif outcome.completed and outcome.release.pixel is not None:
            self._held_px = (self._grasps, np.array(outcome.release.pixel, dtype=np.float64)[:2])
        self._grasps += 1

    def memory_state(self) -> dict[str, Any]:
        """The remembered grasps and images.

        ``void_px`` (``[number, u, v]`` each), ``held_px`` (the same, or None), ``grasps``; with ``motion:
        difference`` also ``motion_latest`` and ``motion_before`` (uint8 images of the comparison copy, or None).
        """
        memory: dict[str, Any] = {
            "void_px": [[k, *p.tolist()] for k, p in self._void_px],
            "held_px": None if self._held_px is None else [self._held_px[0], *self._held_px[1].tolist()],
            "grasps": self._grasps}
        if self.config.motion == "difference":
            memory["motion_latest"] = None if self._latest is None else self._latest.copy()
            memory["motion_before"] = None if self._before is None else self._before.copy()
        return memory

    def load_memory_state(self, state: Any) -> None:
        """Put back what :meth:`memory_state` returned (None: forget everything)."""
        if state is None:
            self.begin_episode()
            return
        self._void_px = [(int(k), np.array(p, dtype=np.float64)) for k, *p in state.get("void_px", [])]
        held = state.get("held_px")
        self._held_px = None if held is None else (int(held[0]), np.array(held[1:], dtype=np.float64))
        self._grasps = int(state.get("grasps", 0))
        latest, before = state.get("motion_latest"), state.get("motion_before")
        self._latest = None if latest is None else np.array(latest, dtype=np.uint8)
        self._before = None if before is None else np.array(before, dtype=np.uint8)

    def trace(self, observation: Observation, *, rng: np.random.Generator) -> AriadneTrace:
        """The percept with what made it (the superpixel graph and the winning walk), for figures."""
        self._last = None
        percept = self.perceive(observation, rng=rng)
        if self._last is None:
            return AriadneTrace(percept=percept, graph=None, nodes=[])
        graph, nodes, scale = self._last
        return AriadneTrace(percept=percept, graph=graph, nodes=nodes, scale=scale)

    def _perceive(self, observation: Observation, *, rng: np.random.Generator) -> Percept:
        frame = observation.image()
        rgb = np.ascontiguousarray(frame.rgb)
        height, width = rgb.shape[:2]
        size = (int(width), int(height))
        cfg = self.config
        changed = self._changed(rgb) if cfg.motion == "difference" else None
        try:
            mask, skeleton_ends, width_px = self._mask(observation)
            ends = self._endpoint_candidates(observation, skeleton_ends)
            scale = _working_scale(width_px, cfg.working_width_px)
            small_rgb, small_mask = _scaled(rgb, mask, scale)
            factor = np.array([small_rgb.shape[1] / width, small_rgb.shape[0] / height])  # (u, v) -> the copy's
            side = cfg.superpixel_px * scale or (max(1.5 * width_px * scale, 3.0) if mask is not None
                                                 else _DEFAULT_SIZE_PX)
            method = cfg.superpixels if cfg.superpixels != "auto" else ("mask_slic" if mask is not None else "slic")
            graph = superpixels(small_rgb, size_px=side, compactness=cfg.compactness, sigma=cfg.sigma,
                                mask=small_mask, method=method, iterations=cfg.iterations)
            if graph.count == 0:
                raise _NoRopeError("no superpixel to walk on")
            params = WalkParams(walks=cfg.walks, greedy_agreement=cfg.greedy_agreement, color_sigma=cfg.color_sigma,
                                kappa=cfg.kappa, max_turn_deg=cfg.max_turn_deg,
                                gap_px=3.0 * graph.size_px if cfg.gap_px < 0 else cfg.gap_px * scale,
                                end_radius_px=cfg.end_radius_px * scale, max_nodes=cfg.max_nodes,
                                min_likelihood=cfg.min_likelihood, bands=cfg.bands,
                                new_band_likelihood=cfg.new_band_likelihood)
            ends = [e * factor for e in ends]
            matching = cfg.choose == "matching" and len(ends) > 2
            if len(ends) <= 2:
                pairs = [(0, 1)]
            elif matching:
                pairs = list(itertools.combinations(range(len(ends)), 2))
            else:
                pairs = partner_ends(graph, ends, params)
            if not pairs:
                raise _NoRopeError(f"no walk from any of the {len(ends)} detected end points reached another")
            tried = [(walk_between(graph, ends[i], ends[j], params, rng=rng), i, j) for i, j in pairs]
            closed = [(r, ends[i], ends[j], i, j) for r, i, j in tried if r.best is not None]
            if not closed:
                raise _NoRopeError(tried[0][0].reason + (f" (tried {len(tried)} pairs of detected end points)"
                                                         if len(tried) > 1 else ""))
            if matching:
                chosen = match_cables([(i, j, r.best.score) for r, _, _, i, j in closed if r.best is not None])
                closed = [closed[k] for k in chosen]
            length = self._rope_length_px(observation) * scale if cfg.choose == "length" else 0.0

            def rank(t: tuple[WalkResult, FloatArray, FloatArray, int, int]) -> tuple[float, ...]:
                return (self._grasp_evidence(graph, *t[:3], factor=factor),
                        self._motion_evidence(graph, *t[:3], factor=factor, changed=changed, width_px=width_px),
                        *self._preference(graph, *t[:3], length_px=length))

            best = max(closed, key=rank)
            if cfg.widen == "all_pairs" and not matching and self._doubts(rank(best)[0]):
                paired = {(i, j) for _, i, j in tried}
                more = [(walk_between(graph, ends[i], ends[j], params, rng=rng), i, j)
                        for i, j in itertools.combinations(range(len(ends)), 2) if (i, j) not in paired]
                closed += [(r, ends[i], ends[j], i, j) for r, i, j in more if r.best is not None]
                best = max(closed, key=rank)
            result, a, b, _, _ = best
        except _NoRopeError as why:
            return Percept(found=False, reason=f"no rope found: {why}", image_size=size)
        assert result.best is not None
        nodes = list(result.best.nodes)
        self._last = (graph, nodes, scale)
        points = np.vstack([a, graph.centroids[nodes], b])
        if (a[1], a[0]) > (b[1], b[0]):
            points = points[::-1]
        curve = spline_path(points, smoothing_px=cfg.smoothing_px * scale)
        full = curve / factor
        if mask is not None:  # the centroids of superpixels split across the rope lie off its axis
            full = _recentred(full, mask, width_px, smoothing_px=cfg.smoothing_px)
        path, length = resample_uniform(full, cfg.n_keypoints)
        if mask is not None:  # the mask's pixels along the walked curve, as wide as the rope
            band = np.zeros((height, width), dtype=np.uint8)
            cv2.polylines(band, [np.round(full * 4.0).astype(np.int32)], False, 1,
                          thickness=max(1, round(width_px + 2.0)), lineType=cv2.LINE_8, shift=2)
            walked: BoolArray = mask & (band > 0)
        else:  # the walked superpixels and those the curve crosses, at the image's size
            walked = np.isin(graph.labels, _crossed(graph, curve, nodes))
            if scale != 1.0:
                walked = cv2.resize(walked.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
        features: dict[str, float | int | str] = {
            "superpixels": graph.count, "superpixel_px": round(graph.size_px / scale, 2), "scale": round(scale, 4),
            "walk_superpixels": len(nodes),
            "walk_score": round(result.best.score, 4), "walks_closed": sum(w.closed for w in result.walks),
            "walks": len(result.walks), "length_px": length, "area_px": int(walked.sum()),
        }
        return Percept(found=True, mask=walked, path=path, image_size=size, features=features)

    def _mask(self, observation: Observation) -> tuple[BoolArray | None, tuple[FloatArray, FloatArray] | None, float]:
        """The mask that bounds the superpixels, its skeleton's end points and the rope's width (px) on it."""
        if self.config.mask == "none":
            return None, None, 0.0
        if self.config.mask == "ground_truth":
            mask = _true_cables_mask(observation)
            return mask, None, _width_px(mask)
        if self._segmenter is not None and self.config.endpoints != "mask_skeleton":  # the mask alone: no skeleton
            mask, pieces = self._segmenter.cable_pieces(np.ascontiguousarray(observation.image().rgb))
            if pieces == 0:
                raise _NoRopeError(f"no rope mask (no cable piece of at least {self._segmenter.config.min_area_px} "
                                   "px)")
            return mask, None, _width_px(mask)
        segmenter = self._segmenter if self._segmenter is not None else ThresholdPerception(self.config.threshold)
        percept = segmenter.perceive(observation, rng=np.random.default_rng(0))
        if not percept.found or percept.mask is None or percept.endpoints is None:
            raise _NoRopeError(f"no rope mask ({percept.reason})")
        half_width = float(percept.features.get("half_width_px", 1.0))
        mask = percept.mask
        if not mask.any():
            raise _NoRopeError("the rope mask is empty")
        return mask, percept.endpoints, 2.0 * half_width

    def _endpoint_candidates(self, observation: Observation, skeleton_ends: tuple[FloatArray, FloatArray] | None,
                             ) -> list[FloatArray]:
        """The end points ``(u, v)`` to walk between: the rope's two, or (detector) the strongest candidates."""
        if self.config.endpoints == "detector":
            found = self._detector.detect(np.ascontiguousarray(observation.image().rgb))
            if len(found) < 2:
                raise _NoRopeError(f"the detector found {len(found)} end point(s), need 2")
            return [np.array(point[:2], dtype=np.float64) for point in found[:self.config.candidates]]
        if self.config.endpoints == "ground_truth_every_cable":
            truth = observation.ground_truth
            others = None if truth is None else truth.extras.get("other_cable_ends_px")
            if others is None:
                raise _NoRopeError("endpoints: ground_truth_every_cable needs the other cables' end points in the "
                                   "observation's ground truth (extras['other_cable_ends_px'])")
            rope = self._endpoints(observation, skeleton_ends)
            return [*rope, *(np.asarray(p, dtype=np.float64) for p in np.asarray(others).reshape(-1, 2))]
        return list(self._endpoints(observation, skeleton_ends))

    def _grasp_evidence(self, graph: Superpixels, result: WalkResult, a: FloatArray, b: FloatArray, *,
                        factor: FloatArray) -> int:
        """What this episode's grasps say of a closed walk: larger is likelier the rope (all equal without any).

        The rope lies where the last grasp that held let go, and has not moved since. So a walk through
        a pixel where the gripper caught nothing after that grasp is not the rope (0); else a walk
        through that release pixel is (3); else a walk through no void pixel at all (2) beats one
        through a void pixel older than the release (1: the rope may have been dropped over it).
        ``a``, ``b``: the walk's ends on the graph's copy.
        """
        if not self._void_px and self._held_px is None:
            return 0
        assert result.best is not None
        curve = np.vstack([a, graph.centroids[list(result.best.nodes)], b])
        radius = max(self.config.feedback_radius_px * float(factor[0]), graph.size_px)  # centroids: a side off
        released = -1 if self._held_px is None else self._held_px[0]
        missed = [k for k, p in self._void_px if _distance_to_polyline(p * factor, curve) <= radius]
        if any(k > released for k in missed):
            return 0
        if self._held_px is not None and _distance_to_polyline(self._held_px[1] * factor, curve) <= radius:
            return 3
        return 1 if missed else 2

    def _changed(self, rgb: NDArray[np.uint8]) -> BoolArray | None:
        """Where ``rgb`` differs from the image before the last grasp that held, on the comparison copy (or None).

        Remembers ``rgb`` (its copy) as the latest image. None before any grasp held in this episode, or
        when the two images differ in size.
        """
        height, width = rgb.shape[:2]
        step = max(1, int(np.ceil(width / self.config.motion_width_px)))
        small = rgb if step == 1 else cv2.resize(rgb, (max(1, width // step), max(1, height // step)),
                                                 interpolation=cv2.INTER_AREA)
        self._latest = np.ascontiguousarray(small, dtype=np.uint8).copy()
        if self._before is None or self._before.shape != self._latest.shape:
            return None
        difference = np.abs(self._latest.astype(np.int16) - self._before.astype(np.int16)).max(axis=2)
        moved = (difference > self.config.motion_threshold).astype(np.uint8)
        return np.asarray(cv2.dilate(moved, np.ones((3, 3), np.uint8)) > 0)

    def _motion_evidence(self, graph: Superpixels, result: WalkResult, a: FloatArray, b: FloatArray, *,
                         factor: FloatArray, changed: BoolArray | None, width_px: float) -> int:
        """How much of a closed walk lies where the image changed since the last grasp that held (``motion``).

        Its length over changed pixels, in units of two rope widths (so walks that both follow the moved
        part tie, and ``choose`` decides between them); 0 for every walk without a changed image.
        ``a``, ``b``: the walk's ends on the graph's copy; ``width_px``: the rope's width in image pixels.
        """
        if changed is None or not changed.any():
            return 0
        assert result.best is not None
        curve = np.vstack([a, graph.centroids[list(result.best.nodes)], b]) / factor  # image pixels
        to_copy = changed.shape[1] * float(factor[0]) / graph.labels.shape[1]  # the comparison copy per image px
        _, length = resample_uniform(curve, 2)
        dense, _ = resample_uniform(curve * to_copy, max(2, int(np.ceil(length * to_copy))))
        rows = np.clip(np.floor(dense[:, 1]).astype(int), 0, changed.shape[0] - 1)
        cols = np.clip(np.floor(dense[:, 0]).astype(int), 0, changed.shape[1] - 1)
        over = float(np.mean(changed[rows, cols])) * length  # image pixels of the walk over changed pixels
        return int(over // max(2.0 * width_px, 1.0))

    def _doubts(self, evidence: float) -> bool:
        """Whether this episode's grasps say the best walk so far is not the rope (``widen``).

        It runs through a pixel where the gripper since caught nothing (evidence 0), or a grasp that held
        let go where no walk runs (evidence below 3): the rope is elsewhere. Never without any grasp.
        """
        if not self._void_px and self._held_px is None:
            return False
        return evidence == 0 or (self._held_px is not None and evidence < 3)

    def _preference(self, graph: Superpixels, result: WalkResult, a: FloatArray, b: FloatArray, *,
                    length_px: float = 0.0) -> tuple[float, float]:
        """How much a closed walk between ``a`` and ``b`` looks like the rope (``choose``), larger is better.

        ``length_px``: the rope's length on the graph's copy (``choose: length``).
        """
        assert result.best is not None
        score = result.best.score
        if self.config.choose in ("longest", "matching"):
            return walk_length_px(graph, result.best, a, b), score
        if self.config.choose == "length":
            return -abs(walk_length_px(graph, result.best, a, b) - length_px) / length_px, score
        return score, 0.0

    def _rope_length_px(self, observation: Observation) -> float:
        """The rope's known length in image pixels (``rope_length_px``, or ``rope_length_m`` through the camera)."""
        if self.config.rope_length_px > 0:
            return self.config.rope_length_px
        camera = observation.image().camera
        step = 0.05
        try:
            centre = camera.pixel_to_plane(np.array([[camera.cx, camera.cy]]), plane_z=observation.table_height)[0]
            probes = centre + np.array([[-step, 0.0, 0.0], [step, 0.0, 0.0], [0.0, -step, 0.0], [0.0, step, 0.0]])
            pixels = camera.project(probes)
        except InvalidInputError as why:
            raise _NoRopeError(f"choose: length with rope_length_m: the work plane is not in view ({why})") from why
        per_metre = 0.5 * (np.linalg.norm(pixels[1] - pixels[0]) + np.linalg.norm(pixels[3] - pixels[2])) / (2 * step)
        if not np.isfinite(per_metre) or per_metre <= 0:
            raise _NoRopeError("choose: length with rope_length_m needs a camera that sees the work plane")
        return float(self.config.rope_length_m * per_metre)

    def _endpoints(self, observation: Observation,
                   skeleton_ends: tuple[FloatArray, FloatArray] | None) -> tuple[FloatArray, FloatArray]:
        """The two end points ``(u, v)`` that seed the walk (from the mask's skeleton or the ground truth)."""
        if self.config.endpoints == "mask_skeleton":
            if skeleton_ends is None:
                raise _NoRopeError("endpoints: mask_skeleton needs a mask")
            return np.asarray(skeleton_ends[0], dtype=np.float64), np.asarray(skeleton_ends[1], dtype=np.float64)
        truth = observation.ground_truth
        if truth is None or truth.cable_vertices is None or len(truth.cable_vertices) < 2:
            raise _NoRopeError("endpoints: ground_truth needs the simulator's rope vertices in the observation")
        ends = observation.image().camera.project(np.asarray(truth.cable_vertices)[[0, -1]])
        return ends[0].astype(np.float64), ends[1].astype(np.float64)


def _distance_to_polyline(point: FloatArray, curve: FloatArray) -> float:
    """The distance from ``point`` ``(u, v)`` to the polyline through ``curve``'s ``(n, 2)`` points."""
    if len(curve) == 1:
        return float(np.linalg.norm(point - curve[0]))
    start, step = curve[:-1], np.diff(curve, axis=0)
    along = np.clip(np.einsum("ij,ij->i", point - start, step) / np.maximum(np.einsum("ij,ij->i", step, step),
                                                                              1e-12), 0.0, 1.0)
    return float(np.min(np.linalg.norm(start + along[:, None] * step - point, axis=1)))


def _recentred(curve: FloatArray, mask: BoolArray, width_px: float, *, smoothing_px: float) -> FloatArray:
    """``curve`` moved onto the mask's axis, then smoothed by a B-spline again.

    Each point (every 2 px) moves to the ridge of the mask's distance transform along the curve's
    normal, within half the rope's width either side.
    """
    _, length = resample_uniform(curve, 2)
    dense, _ = resample_uniform(curve, max(4, int(length / 2.0)))
    tangent = np.gradient(dense, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    reach = max(1.0, 0.5 * width_px)
    offsets = np.linspace(-reach, reach, 2 * int(np.ceil(2.0 * reach)) + 1)
    distance = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)
    probes = dense[:, None, :] + offsets[None, :, None] * normal[:, None, :]  # (n, k, 2) as (u, v)
    values = cv2.remap(distance, (probes[..., 0] - 0.5).astype(np.float32), (probes[..., 1] - 0.5).astype(np.float32),
                       interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
    best = np.argmax(values, axis=1)
    moved = dense + offsets[best][:, None] * normal
    moved[values.max(axis=1) <= 0] = dense[values.max(axis=1) <= 0]  # off the mask (a gap): left as walked
    return spline_path(moved, smoothing_px=max(smoothing_px, 0.5))


def _working_scale(width_px: float, working_width_px: float) -> float:
    """The scale of the copy the walk runs on: ``1 / k`` for the integer ``k`` nearest ``width_px / working_width_px``.

    An integer fraction makes the area-averaged copy an exact average of ``k x k`` blocks (OpenCV's
    fast path, 2-3x quicker than an arbitrary factor at 960x600); the rope is then between about
    0.7 and 1.5 times ``working_width_px`` wide on the copy. Never enlarged; 1 when
    ``working_width_px`` is 0.
    """
    if working_width_px <= 0 or width_px <= working_width_px:
        return 1.0
    return 1.0 / max(1, round(width_px / working_width_px))


def _scaled(rgb: NDArray[np.uint8], mask: BoolArray | None,
            scale: float) -> tuple[NDArray[np.uint8], BoolArray | None]:
    """The image (area-averaged) and the mask (a pixel kept where a quarter of it was) at ``scale``."""
    if scale == 1.0:
        return rgb, mask
    height, width = rgb.shape[:2]
    size = (max(1, round(width * scale)), max(1, round(height * scale)))
    small = np.ascontiguousarray(cv2.resize(rgb, size, interpolation=cv2.INTER_AREA), dtype=np.uint8)
    if mask is None:
        return small, None
    cover = cv2.resize(mask.astype(np.float32), size, interpolation=cv2.INTER_AREA)
    return small, np.asarray(cover >= 0.25)


def _true_cables_mask(observation: Observation) -> BoolArray:
    """The simulator's mask of every cable in view: the rope's and the other cables' (``mask: ground_truth``)."""
    truth = observation.ground_truth
    if truth is None or truth.cable_mask is None:
        raise _NoRopeError("mask: ground_truth needs the simulator's cable mask in the observation")
    mask = np.asarray(truth.cable_mask, dtype=bool)
    others = truth.object_masks.get("cable")
    if others is not None:
        mask = mask | np.asarray(others, dtype=bool)
    if not mask.any():
        raise _NoRopeError("the simulator's cable mask is empty (no rope in view)")
    return mask


def _width_px(mask: BoolArray, *, preview_px: int = 320) -> float:
    """A cable mask's width (px): twice the median distance from its skeleton to the background.

    Measured on a copy at most ``preview_px`` wide (an integer fraction of the mask) and scaled back.
    """
    step = max(1, int(np.ceil(mask.shape[1] / preview_px)))
    if step > 1:
        size = (max(1, mask.shape[1] // step), max(1, mask.shape[0] // step))
        small = cv2.resize(mask.astype(np.float32), size, interpolation=cv2.INTER_AREA) >= 0.25
        return step * _width_px(np.asarray(small), preview_px=size[0])
    skeleton = np.asarray(skeletonize(mask), dtype=np.bool_)  # type: ignore[no-untyped-call]
    distance = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)
    return 2.0 * max(float(np.median(distance[skeleton])) - 0.5, 0.5) if skeleton.any() else 1.0


def _crossed(graph: Superpixels, curve: FloatArray, nodes: list[int]) -> list[int]:
    """The walk's superpixels and every other one its curve passes over (a step may skip a sliver)."""
    _, length = resample_uniform(curve, 2)
    dense, _ = resample_uniform(curve, max(2, 2 * int(np.ceil(length))))  # two samples per pixel of path
    height, width = graph.labels.shape
    cols = np.clip(np.floor(dense[:, 0]).astype(int), 0, width - 1)
    rows = np.clip(np.floor(dense[:, 1]).astype(int), 0, height - 1)
    under = set(graph.labels[rows, cols].tolist()) - {0}
    return sorted(under | set(nodes))
